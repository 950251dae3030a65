#!/usr/bin/env bash
# Installs the Debian 12 packages monoalt needs to build, test and run (only what is missing).
set -euo pipefail
packages=(
  build-essential cmake ninja-build pkg-config git
  libopencv-dev libeigen3-dev libgeographiclib-dev libgps-dev libcomedi-dev
  libspdlog-dev libyaml-cpp-dev libcli11-dev libhwy-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libavformat-dev libavcodec-dev libswscale-dev
  gpsd gpsd-clients ffmpeg
  chromium  # tests/integration/test_report.cpp: replay's report.html loaded in a headless browser
  python3 bc  # scripts/bench.sh: its table and timings
  # scripts/sanitize.sh and scripts/fuzz.sh: clang 14, its sanitizer and libFuzzer runtimes
  # (libclang_rt.{asan,ubsan,tsan,fuzzer}), llvm-symbolizer for the reports' stacks.
  clang-14 libclang-rt-14-dev llvm-14
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
$sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
