#!/usr/bin/env bash
# Builds monoalt (Release) and runs the whole benchmark suite, printing one table of medians and
# ratios: matchers (reference, fast per SIMD target), the downward pipeline (formats, search
# ranges, sub-pixel fits), the OpenCV peers (DIS, pyramidal Lucas-Kanade) with their motion error,
# the downward stages one by one, the skyline stage, and replay throughput on simulated H.264 and
# FFV1 bundles (with decoding).
# Usage: scripts/bench.sh [REPETITIONS] [replay]   (default 5; the machine is shared: medians of
# one run; "replay": the replay throughput part only)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-5}
replay_only=0
[ "${2:-}" = replay ] && replay_only=1
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DMONOALT_WERROR=ON >/dev/null
if [ "$replay_only" = 1 ]; then
  cmake --build build -j2 --target monoalt >/dev/null
else
  cmake --build build -j2 --target bench_downward bench_stages bench_skyline monoalt >/dev/null
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

common=(--benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true --benchmark_format=json)
if [ "$replay_only" = 1 ]; then
  echo '{"benchmarks": []}' >"$tmp/downward.json"
  echo '{"benchmarks": []}' >"$tmp/skyline.json"
  echo '{"benchmarks": []}' >"$tmp/stages.json"
else
  echo "bench: downward suite ($reps repetitions)..." >&2
  build/bench/bench_downward "${common[@]}" >"$tmp/downward.json"
  echo "bench: skyline..." >&2
  build/bench/bench_skyline "${common[@]}" >"$tmp/skyline.json"
  echo "bench: downward stages..." >&2
  build/bench/bench_stages "${common[@]}" >"$tmp/stages.json"
fi

# Replay throughput (SPEC section 9): simulated flights of 4 s and 20 s (120 and 600 frames) over
# the construction-site photograph, H.264 and FFV1, downward camera alone and with the forward
# camera; each replayed REPETITIONS times with default settings (and --no-plot), wall time of the
# whole command, median. Decoding alone: ffmpeg on one thread, every stream of the bundle, median.
# Process start: `monoalt --help` (loading monoalt's ~265 shared libraries), median.
seconds() { date +%s.%N; }
median() { python3 -c 'import sys, statistics; print(statistics.median(float(x) for x in sys.argv[1:]))' "$@"; }
fastest() { python3 -c 'import sys; print(min(float(x) for x in sys.argv[1:]))' "$@"; }  # least disturbed run
startup=()
for _ in $(seq "$reps"); do
  t0=$(seconds); build/monoalt --help >/dev/null; t1=$(seconds)
  startup+=("$(echo "$t1 - $t0" | bc -l)")
done
echo "startup $(median "${startup[@]}")" >"$tmp/replay.txt"
for flight in "h264 4" "h264 20" "ffv1 4" "ffv1 20" "h264 4 forward" "h264 20 forward" "ffv1 4 forward"; do
  read -r codec duration cameras <<<"$flight"
  name="${codec}_${duration}s${cameras:+_$cameras}"
  echo "bench: replay $name..." >&2
  horizon=()
  [ -n "$cameras" ] && horizon=(--horizon data/horizon/horizon_mountains_meadow_1.jpg)
  build/monoalt simulate --texture data/textures/aerial_construction_roads_1.jpg --out "$tmp/$name" \
    --duration "$duration" --codec "$codec" "${horizon[@]}" --quiet >/dev/null
  frames=$(($(wc -l <"$tmp/$name/down.csv") - 1))
  replay=() decode=()
  for _ in $(seq "$reps"); do
    t0=$(seconds)
    build/monoalt replay "$tmp/$name" --out "$tmp/out_$name" --quiet --no-plot >/dev/null
    t1=$(seconds)
    for video in "$tmp/$name"/*.mkv; do ffmpeg -v error -threads 1 -i "$video" -f null - 2>/dev/null; done
    t2=$(seconds)
    replay+=("$(echo "$t1 - $t0" | bc -l)")
    decode+=("$(echo "$t2 - $t1" | bc -l)")
  done
  echo "$name $frames $(median "${replay[@]}") $(median "${decode[@]}") $(fastest "${replay[@]}")" >>"$tmp/replay.txt"
  rm -rf "$tmp/$name" "$tmp/out_$name"
done
python3 - "$tmp" <<'EOF'
import json, sys
tmp = sys.argv[1]
rows = {}
def load(path):
    for b in json.load(open(path))["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        name = b["run_name"].split("/min_time")[0]
        rows[name] = b
load(f"{tmp}/downward.json")
load(f"{tmp}/skyline.json")
load(f"{tmp}/stages.json")

def ms(b):  # CPU time in ms
    scale = {"ns": 1e-6, "us": 1e-3, "ms": 1.0, "s": 1e3}[b["time_unit"]]
    return b["cpu_time"] * scale

def per_pair_ms(b):
    return b["us_per_pair"] * 1e-3 if "us_per_pair" in b else ms(b)

print(f"{'benchmark':42} {'median':>11} {'ratio':>24}  notes")
ref = rows.get("BM_MatchReference")
for name, b in rows.items():
    if not name.startswith("BM_Match"):
        continue
    t = ms(b)
    ratio = f"{ms(ref) / t:8.1f}x the reference" if ref and b is not ref else ""
    print(f"{name:42} {t:8.3f} ms {ratio:>24}  {int(b.get('blocks', 0))} feature blocks, one frame, identical results")
ours = rows.get("BM_Pipeline/640x480i")
for name, b in rows.items():
    if not name.startswith("BM_Pipeline"):
        continue
    t = per_pair_ms(b)
    ratio = f"{ms(ref) / t:8.1f}x ref. matcher" if ref and "640x480i" in name and "search" not in name else ""
    print(f"{name:42} {t:8.3f} ms {ratio:>24}  per pair; {b['feature_blocks']:.0f} feature blocks, "
          f"valid {100 * b['valid_fraction']:.0f} %, motion error median {b['err_px']:.3f} px")
for name, b in rows.items():
    if not name.startswith("BM_Peer"):
        continue
    t = per_pair_ms(b)
    ratio = f"ours/peer {per_pair_ms(ours) / t:8.2f}" if ours else ""
    print(f"{name:42} {t:8.3f} ms {ratio:>24}  per pair (640x480i); motion error median {b['err_px']:.3f} px")
for name, b in rows.items():
    if name.startswith("BM_Skyline"):
        print(f"{name:42} {ms(b):8.3f} ms {'':>24}  skyline stage (bench_skyline)")
for name, b in rows.items():
    if name.startswith("BM_Stage"):
        print(f"{name:42} {ms(b):8.3f} ms {'':>24}  one stage of one field pair (bench_stages)")
startup_s = 0.0
for line in open(f"{tmp}/replay.txt"):
    if line.startswith("startup "):
        startup_s = float(line.split()[1])
        print(f"{'process start (monoalt --help)':42} {startup_s * 1e3:8.0f} ms")
        continue
    name, frames, replay_s, decode_s, fastest_s = line.split()
    frames, replay_s, decode_s, fastest_s = int(frames), float(replay_s), float(decode_s), float(fastest_s)
    pps = (frames - 1) / replay_s
    after_start = (frames - 1) / max(replay_s - startup_s, 1e-9)
    print(f"{'replay ' + name:42} {pps:8.0f} /s {'replay/decode ' + format(replay_s / decode_s, '.2f'):>24}"
          f"  frame pairs per second incl. decoding and process start ({frames} frames: replay {replay_s:.2f} s,"
          f" fastest {fastest_s:.2f} s, decoding alone {decode_s:.2f} s; {after_start:.0f} /s after the process start)")
EOF
