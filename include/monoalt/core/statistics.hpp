// Order statistics shared by the pipeline and the replay summary.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

namespace monoalt::core {

/// Quantile q (clamped to [0, 1]) of values sorted ascending, interpolated linearly between the
/// two nearest ranks. `sorted` must not be empty.
inline double sortedQuantile(const std::vector<double>& sorted, double q) {
  const double pos = std::clamp(q, 0.0, 1.0) * double(sorted.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(pos));
  const std::size_t j = std::min(i + 1, sorted.size() - 1);
  return sorted[i] + (pos - double(i)) * (sorted[j] - sorted[i]);
}

}  // namespace monoalt::core
