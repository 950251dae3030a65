#!/usr/bin/env bash
# Installs what is missing, builds, and replays the bundled sample flight into out/sample.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
scripts/build.sh
./build/monoalt replay data/sample_flight --out out/sample
echo "report: out/sample/report.html (open in a browser), plot: out/sample/altitude.png, telemetry: out/sample/altitude.csv, out/sample/control.csv"
