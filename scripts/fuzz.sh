#!/usr/bin/env bash
# Fuzzing stage of .ci/run (after scripts/test.sh): the libFuzzer targets
# of tests/fuzz (clang, ASan+UBSan, in build-asan, the
# tree of scripts/sanitize.sh's unit tests). First every kept case (seed corpus and regressions)
# once, as ctest -L fuzz; then each target mutates for a bounded time from its seed corpus.
# Usage: scripts/fuzz.sh [SECONDS_PER_TARGET] (default 40). A crash, leak, UB report, uncaught
# exception, hang (-timeout) or blow-up (-rss_limit_mb) fails; its input is left in
# build-asan/fuzz/artifacts/TARGET/: fix the bug and keep the input in tests/fuzz/regressions/TARGET/.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/require-clang.sh
seconds=${1:-40}
jobs=$(nproc)
cxx=${MONOALT_CLANG:-clang++-14}
# The sanitizers' reports name source lines through llvm-symbolizer (package llvm-14).
export PATH=/usr/lib/llvm-14/bin:$PATH
targets=(fuzz_nmea fuzz_settings fuzz_frames_csv fuzz_calibration_csv fuzz_truth_csv fuzz_control_request fuzz_mavlink)

echo "fuzz: configure and build build-asan ($(date -u +%T))"
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=Release -DMONOALT_WERROR=ON -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_CXX_FLAGS=-gline-tables-only -DMONOALT_SANITIZE=address,undefined -DMONOALT_BUILD_BENCH=OFF \
  -DMONOALT_FUZZ=ON >/dev/null
cmake --build build-asan -j"$jobs" --target fuzzers

echo "fuzz: replaying the kept cases ($(date -u +%T))"
ctest --test-dir build-asan -L fuzz --output-on-failure -j"$jobs"

echo "fuzz: ${seconds}s per target, $jobs at a time ($(date -u +%T))"
rm -rf build-asan/fuzz
fuzz_one() {
  local t=$1 work=build-asan/fuzz
  local dict=()
  [ -f "tests/fuzz/$t.dict" ] && dict=(-dict="tests/fuzz/$t.dict")
  mkdir -p "$work/corpus/$t" "$work/artifacts/$t"
  # New inputs go to the first (scratch) directory, never into the source tree.
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    "build-asan/tests/fuzz/$t" -max_total_time="$seconds" -timeout=5 -rss_limit_mb=2048 -print_final_stats=1 "${dict[@]}" \
    -artifact_prefix="$work/artifacts/$t/" "$work/corpus/$t" "tests/fuzz/corpus/$t" >"$work/$t.log" 2>&1
}
mkdir -p build-asan/fuzz
failed=()
pids=()
names=()
for t in "${targets[@]}"; do
  fuzz_one "$t" &
  pids+=($!)
  names+=("$t")
  if [ ${#pids[@]} -ge "$jobs" ]; then
    for i in "${!pids[@]}"; do wait "${pids[$i]}" || failed+=("${names[$i]}"); done
    pids=()
    names=()
  fi
done
for i in "${!pids[@]}"; do wait "${pids[$i]}" || failed+=("${names[$i]}"); done

for t in "${targets[@]}"; do
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "build-asan/fuzz/$t.log")
  cov=$(grep -o 'cov: [0-9]*' "build-asan/fuzz/$t.log" | tail -n 1)
  echo "fuzz: $t: ${runs:-?} runs, ${cov:-cov: ?}"
done
if [ ${#failed[@]} -gt 0 ]; then
  for t in "${failed[@]}"; do
    echo "fuzz: $t FAILED, its log:" >&2
    grep -v -E '^#[0-9]+' "build-asan/fuzz/$t.log" | tail -n 60 >&2
    ls "build-asan/fuzz/artifacts/$t/" >&2
  done
  exit 1
fi
echo "fuzz: done ($(date -u +%T))"
