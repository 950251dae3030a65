#!/usr/bin/env bash
# Builds monoalt (Release) and runs the whole benchmark suite, printing one table of medians and
# ratios: matchers (reference, fast per SIMD target), the downward pipeline (formats, search
# ranges, sub-pixel fits), the OpenCV peers (DIS, pyramidal Lucas-Kanade) with their motion error,
# the skyline stage, and replay throughput on simulated H.264 and FFV1 bundles (with decoding).
# Usage: scripts/bench.sh [REPETITIONS]   (default 5; the machine is shared: medians of one run)
set -euo pipefail
cd "$(dirname "$0")/.."
reps=${1:-5}
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release -DMONOALT_WERROR=ON >/dev/null
cmake --build build -j2 --target bench_downward bench_skyline monoalt >/dev/null
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

common=(--benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true --benchmark_format=json)
echo "bench: downward suite ($reps repetitions)..." >&2
build/bench/bench_downward "${common[@]}" >"$tmp/downward.json"
echo "bench: skyline..." >&2
build/bench/bench_skyline "${common[@]}" >"$tmp/skyline.json"

# Replay throughput: a 4 s simulated flight (120 frames) per codec, replayed with default settings;
# decoding alone (ffmpeg, one thread) for the FFV1 ratio of SPEC section 9.
seconds() { date +%s.%N; }
for codec in h264 ffv1; do
  echo "bench: replay $codec..." >&2
  build/monoalt simulate --texture data/textures/aerial_construction_roads_1.jpg --out "$tmp/$codec" \
    --duration 4 --codec "$codec" --quiet >/dev/null
  frames=$(($(wc -l <"$tmp/$codec/down.csv") - 1))
  t0=$(seconds)
  build/monoalt replay "$tmp/$codec" --out "$tmp/out_$codec" --quiet --no-plot >/dev/null
  t1=$(seconds)
  ffmpeg -v error -threads 1 -i "$tmp/$codec/down.mkv" -f null - 2>/dev/null
  t2=$(seconds)
  echo "$codec $frames $(echo "$t1 - $t0" | bc -l) $(echo "$t2 - $t1" | bc -l)" >>"$tmp/replay.txt"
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
for line in open(f"{tmp}/replay.txt"):
    codec, frames, replay_s, decode_s = line.split()
    frames, replay_s, decode_s = int(frames), float(replay_s), float(decode_s)
    pps = (frames - 1) / replay_s
    print(f"{'replay ' + codec:42} {pps:8.0f} /s {'replay/decode ' + format(replay_s / decode_s, '.2f'):>24}"
          f"  frame pairs per second incl. decoding ({frames} frames: replay {replay_s:.2f} s, decoding alone {decode_s:.2f} s)")
EOF
