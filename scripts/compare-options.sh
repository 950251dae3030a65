#!/usr/bin/env bash
# Replays simulated bundles with the default settings and with each paper-faithful alternative,
# printing valid fraction and error medians: the figures behind docs/accuracy.md.
# Usage: scripts/compare-options.sh BUNDLE_DIR...   (e.g. build/test-scratch/e2e_*/flight)
set -euo pipefail
bin="$(dirname "$0")/../build/monoalt"
variants=("default:" "feature_rule=paper:--set down.feature_rule=paper"
  "trust_rule=paper:--set down.trust_rule=paper"
  "subpixel=equiangular:--set down.subpixel_fit=equiangular"
  "subpixel=parabola:--set down.subpixel_fit=parabola"
  "lk_presmooth=0:--set down.lk_presmooth_sigma=0"
  "disparity=paper:--set down.disparity_model=paper"
  "speed=geodesic:--set gps.speed_source=geodesic" "speed=receiver:--set gps.speed_source=receiver"
  "fused_smooth_only:--set gps.manoeuvre_snap_noise_mps4=0")
out=$(mktemp -d)
printf '%-28s %-22s %8s %10s %8s %10s %10s\n' bundle variant valid alt_med alt_p95 speed_med dir_med
for b in "$@"; do
  name=$(basename "$(dirname "$b")")
  for v in "${variants[@]}"; do
    label=${v%%:*}; args=${v#*:}
    # shellcheck disable=SC2086
    s=$("$bin" replay "$b" --out "$out" --quiet --no-plot $args 2>/dev/null || true)
    valid=$(sed -n 's/^valid altitude.*(\(.*\) %)/\1/p' <<<"$s")
    alt=$(sed -n 's/^err altitude raw  median \([^ ]*\) %, p95 \([^ ]*\) %.*/\1 \2/p' <<<"$s")
    spd=$(sed -n 's/^err speed (gps)   median \([^ ]*\) %.*/\1/p' <<<"$s")
    dir=$(sed -n 's/^err direction     median \([^ ]*\) deg.*/\1/p' <<<"$s")
    printf '%-28s %-22s %8s %10s %8s %10s %10s\n' "$name" "$label" "${valid:-?}" ${alt:-nan nan} "${spd:-nan}" "${dir:-nan}"
  done
done
rm -rf "$out"
