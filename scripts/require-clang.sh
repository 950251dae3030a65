# Sourced by scripts/sanitize.sh and scripts/fuzz.sh: stops with one line naming a missing package
# of clang 14, its sanitizer and libFuzzer runtimes, or llvm-symbolizer.
for p in clang-14 libclang-rt-14-dev llvm-14; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" ||
    { echo "$(basename "$0"): error: package $p is missing (apt-get install clang-14 libclang-rt-14-dev llvm-14)" >&2; exit 2; }
done
