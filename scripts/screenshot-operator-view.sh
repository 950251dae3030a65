#!/usr/bin/env bash
# Takes docs/operator_view.png: the daemon with its operator view under Xvfb, playing a simulated
# flight with both cameras (the forward one a horizon photograph rolled by the aircraft's
# attitude), with gpsd from gpsfake.
# Needs: xvfb, gpsd-clients, ffmpeg (scripts/install-deps.sh). Usage: scripts/screenshot-operator-view.sh [BUILD_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=${1:-$root/build}
monoalt=$build/monoalt
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
"$monoalt" simulate --quiet --texture "$root/data/textures/aerial_construction_roads_1.jpg" --out "$work/flight" \
  --altitude 27 --speed 12 --duration 12 --seed 11 --codec h264 \
  --horizon "$root/data/horizon/horizon_lake_pier_dusk_1.jpg" --horizon-row 0.45 --roll-amplitude 6 --roll-period 6 \
  --pitch-amplitude 1 --pitch-period 9
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
gpsfake -1 -q -c 0.0333 -P "$port" "$work/flight/gps.nmea" > "$work/gpsfake.log" 2>&1 &
sleep 2.5
Xvfb :97 -screen 0 1280x680x24 -nolisten tcp > "$work/xvfb.log" 2>&1 &
sleep 1
DISPLAY=:97 "$monoalt" run --from-bundle "$work/flight" --socket "$work/ctl.sock" --set dac.kind=csv \
  --set dac.csv_path="$work/dac.csv" --set gps.host=127.0.0.1 --set gps.port="$port" > "$work/run.log" 2>&1 &
sleep 4
"$monoalt" ctl --socket "$work/ctl.sock" auto || true
sleep 2
ffmpeg -loglevel error -y -f x11grab -video_size 1280x680 -i :97 -frames:v 1 "$root/docs/operator_view.png"
"$monoalt" ctl --socket "$work/ctl.sock" status
echo "wrote $root/docs/operator_view.png"
