// Axis arithmetic shared by the PNG and the SVG plots: round tick steps and their labels.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

namespace monoalt::ui::detail {

/// A step of 1, 2 or 5 times a power of ten giving about `target_ticks` ticks over `range`.
inline double niceStep(double range, int target_ticks) {
  const double raw = range / std::max(1, target_ticks);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (raw <= m * mag) return m * mag;
  }
  return 10.0 * mag;
}

/// `v` with as many decimals as the step needs.
inline std::string tickLabel(double v, double step) {
  char buf[32];
  const int decimals = step >= 1.0 ? 0 : static_cast<int>(std::ceil(-std::log10(step)));
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

}  // namespace monoalt::ui::detail
