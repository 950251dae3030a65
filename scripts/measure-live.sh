#!/usr/bin/env bash
# Measures the running daemon (SPEC section 9): frame-arrival-to-D/A latency (median, p99) and
# resident memory over a long run with both streams at 30 fps (the bundle's forward camera, or,
# in a bundle without one, its downward video played as the forward camera too), gpsd from
# gpsfake, AUTO, CSV D/A. Add `-- --set down.attitude_compensation=off` for the latency without
# compensation (a downward frame then never waits for the forward camera).
# Usage: scripts/measure-live.sh BUNDLE_DIR [BUILD_DIR] [-- RUN_ARGS...]   (make a bundle: monoalt simulate
# --duration 180 --codec h264 ...; RUN_ARGS go to `monoalt run`, e.g. -- --record /tmp/rec --set record.codec=ffv1)
set -euo pipefail
bundle=$(cd "$1" && pwd)
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build
if [[ $# -ge 2 && $2 != -- ]]; then build=$2; fi
monoalt=$build/monoalt
run_args=()
for ((i = 2; i <= $#; i++)); do
  if [[ ${!i} == -- ]]; then run_args=("${@:i+1}"); break; fi
done
forward_video=$bundle/down.mkv forward_csv=$bundle/down.csv
if [[ -f $bundle/forward.mkv ]]; then forward_video=$bundle/forward.mkv forward_csv=$bundle/forward.csv; fi
work=$(mktemp -d)
trap 'kill $(jobs -p) 2>/dev/null || true; rm -rf "$work"' EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
gpsfake -1 -q -c 0.0333 -P "$port" "$bundle/gps.nmea" > "$work/gpsfake.log" 2>&1 &
sleep 2.5
"$monoalt" run --headless --socket "$work/ctl.sock" \
  --set capture.down.source=file --set capture.down.video="$bundle/down.mkv" --set capture.down.frames_csv="$bundle/down.csv" \
  --set capture.forward.source=file --set capture.forward.video="$forward_video" --set capture.forward.frames_csv="$forward_csv" \
  --set dac.kind=csv --set dac.csv_path="$work/dac.csv" --set gps.host=127.0.0.1 --set gps.port="$port" "${run_args[@]}" > "$work/run.log" 2>&1 &
pid=$!
sleep 4
"$monoalt" ctl --socket "$work/ctl.sock" auto || true
duration=$(awk -F, 'NR==2{a=$2} END{print int($2-a)}' "$bundle/down.csv")
echo "t_s rss_mb"
for ((t = 0; t + 10 < duration; t += 10)); do
  echo "$t $(awk '/VmRSS/{printf "%.1f", $2/1024}' /proc/$pid/status)"
  sleep 10
done
"$monoalt" ctl --socket "$work/ctl.sock" status
kill -TERM $pid; wait $pid || true
grep -E "latency frame->D/A|stopped|recording" "$work/run.log"
