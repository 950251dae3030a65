#!/usr/bin/env bash
# Sanitizer stages of .ci/run (after scripts/test.sh), clang from Debian:
#   asan  the unit tests under ASan+UBSan (UBSan halts on the first error) in build-asan, the tree
#         scripts/fuzz.sh builds its fuzzers in; the forward corpus (test_skyline_corpus, minutes
#         in Release) is left to the Release run;
#   tsan  the daemon's threads under TSan in build-tsan: the daemon integration tests (the real
#         binary against gpsfake) and the unit tests of the threaded parts (control socket,
#         recorder, prefetching and real-time file sources).
# Usage: scripts/sanitize.sh [asan|tsan]... (default: both). Only the targets a stage runs are built.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/require-clang.sh
jobs=$(nproc)
cxx=${MONOALT_CLANG:-clang++-14}
# The sanitizers' reports name source lines through llvm-symbolizer (package llvm-14).
export PATH=/usr/lib/llvm-14/bin:$PATH
stages=("$@")
[ ${#stages[@]} -gt 0 ] || stages=(asan tsan)

# Release (the optimiser the suite's timings assume) with line tables for the reports.
configure() {
  local dir=$1 sanitize=$2
  shift 2
  cmake -S . -B "$dir" -G Ninja -DCMAKE_BUILD_TYPE=Release -DMONOALT_WERROR=ON -DCMAKE_CXX_COMPILER="$cxx" \
    -DCMAKE_CXX_FLAGS=-gline-tables-only -DMONOALT_SANITIZE="$sanitize" -DMONOALT_BUILD_BENCH=OFF "$@" >/dev/null
}

stamp() { echo "sanitize: $* ($(date -u +%T), ${SECONDS}s)"; }

run_asan() {
  stamp "asan: configure and build build-asan"
  configure build-asan address,undefined -DMONOALT_FUZZ=ON
  local targets=(test_altitude test_attitude test_capture test_video_file_source test_media_writer test_control
    test_dac test_gps test_gpsd test_nmea_log_source test_visual_gyro test_runtime test_session test_sim
    test_skyline test_vision test_block_matcher_targets test_vision_targets test_smoothing)
  cmake --build build-asan -j"$jobs" --target "${targets[@]}"
  stamp "asan: unit tests"
  # detect_leaks: LeakSanitizer too; halt_on_error with UBSan's -fno-sanitize-recover: the first
  # report fails the test. suppressions: leaks inside uninstrumented system libraries only.
  ASAN_OPTIONS=detect_leaks=1:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1 \
  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  LSAN_OPTIONS=suppressions=$PWD/tests/sanitizers/lsan.supp:print_suppressions=0 \
    ctest --test-dir build-asan -L unit -E '^(SkylineCorpus\.|test_skyline_corpus$)' --output-on-failure -j"$jobs" --timeout 900
  stamp "asan: done"
}

run_tsan() {
  stamp "tsan: configure and build build-tsan"
  configure build-tsan thread -DMONOALT_BUILD_TESTS=ON
  cmake --build build-tsan -j"$jobs" --target monoalt test_daemon_control test_daemon_faults test_daemon_gpsd \
    test_daemon_gps_time test_runtime test_capture test_video_file_source test_mavlink_daemon
  stamp "tsan: daemon and threaded unit tests"
  # One at a time: TSan slows the code 5-15x and the real-time file source is held to its
  # schedule. Left out: the daemon tests that assert real-time figures a TSan-slowed pipeline
  # does not reach: 60 frames compared with a live GPS speed, and no frame dropped by a pipeline
  # catching up after its source came back, and live altitudes from a GGA-only log that ends with
  # the video; the same threads run under TSan in the other Daemon tests. Nor the autopilot-
  # attitude accuracy test (MavlinkAttitude): its live pairs, paired anew after the drops a
  # TSan-slowed pipeline makes, failed in one of five runs on a clean clone; its threads (the
  # MAVLink link, the daemon) run under TSan in MavlinkLink and MavlinkDaemon.
  TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp \
    ctest --test-dir build-tsan \
    -R '^(Daemon|ControlSocket|Recorder|RealtimeFileSource|OpenFrameSource|VideoFileSource|MavlinkLink|MavlinkDaemon)\.' \
    -E '^Daemon\.(AutoOverGpsfakeMatchesReplay|AFileSourceThatErrorsAndVanishesComesBackAtThePresent|AGgaOnlyReceiverOverGpsd)' --output-on-failure -j1 --timeout 900
  stamp "tsan: done"
}

for s in "${stages[@]}"; do
  case $s in
    asan) run_asan ;;
    tsan) run_tsan ;;
    *) echo "sanitize: unknown stage '$s' (asan, tsan)" >&2; exit 2 ;;
  esac
done
