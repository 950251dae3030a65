// Direction histogram and the 8-sector validity rule.
#include "monoalt/vision/direction.hpp"

#include <cmath>
#include <utility>

#include "monoalt/core/units.hpp"

namespace monoalt::vision {
namespace {

// The angle of (x, y) in degrees: atan2's [-180, 180] moved up into [0, 360]. Not core::wrap360:
// an angle a hair below 0 (within 2.8e-14 degree) gives 360.0 here, 0 there. The bins (an int
// mod 360) and the sectors (at most 7) take 360.0 in, and this file's angles have always had it,
// so it is kept: the directions and sector counts stay what they were.
double angleDeg360(double y, double x) {
  const double a = std::atan2(y, x) * core::kRadToDeg;
  return a < 0.0 ? a + 360.0 : a;
}

}  // namespace

double angularDistanceDeg(double a_deg, double b_deg) {
  const double d = core::wrap360(a_deg - b_deg);
  return d > 180.0 ? 360.0 - d : d;
}

double vectorAngleDeg(double u_px, double v_px) { return angleDeg360(-v_px, u_px); }

DirectionResult findDirection(const std::vector<MotionVector>& vectors, cv::Point2d principal_point_px,
                              const DirectionParams& params) {
  DirectionResult r;
  findDirection(vectors, principal_point_px, params, r);
  return r;
}

void findDirection(const std::vector<MotionVector>& vectors, cv::Point2d principal_point_px,
                   const DirectionParams& params, DirectionResult& r) {
  std::vector<bool> flags = std::move(r.is_direction_vector);  // its storage is reused
  r = DirectionResult{};
  flags.assign(vectors.size(), false);
  r.is_direction_vector = std::move(flags);
  // Vectors shorter than min_magnitude_px have no direction to vote for (nor to be one). Each
  // vector's angle is computed once (-1 for the unbinned; angles are in [0, 360) or NaN): the
  // histogram and the selection below read the same doubles. The storage is kept between calls
  // and follows the capacity of the caller's vector (a caller reusing its vector, as the analyser
  // does, allocates nothing here either).
  thread_local std::vector<double> angles;
  angles.reserve(vectors.capacity());
  angles.resize(vectors.size());
  std::array<int, 360> hist{};
  int binned_count = 0;
  for (std::size_t i = 0; i < vectors.size(); ++i) {
    const MotionVector& v = vectors[i];
    if (!(std::hypot(v.u_px, v.v_px) >= params.min_magnitude_px)) {
      angles[i] = -1.0;
      continue;
    }
    angles[i] = vectorAngleDeg(v.u_px, v.v_px);
    ++binned_count;
    ++hist[static_cast<std::size_t>(static_cast<int>(angles[i]) % 360)];
  }
  if (binned_count == 0) return;
  // Circular mean filter; the integer sum is the mean up to a constant factor. A sliding window:
  // sums[b] = hist[b - half] + ... + hist[b + half] (indices mod 360).
  const int half = params.smoothing_bins / 2;
  auto bin = [&](int b) { return hist[static_cast<std::size_t>(((b % 360) + 360) % 360)]; };
  std::array<int, 360> sums{};
  int sum = 0;
  for (int k = -half; k <= half; ++k) sum += bin(k);
  for (int b = 0; b < 360; ++b) {
    sums[static_cast<std::size_t>(b)] = sum;
    sum += bin(b + half + 1) - bin(b - half);
  }
  int best_bin = 0;
  int best_sum = -1;
  for (int b = 0; b < 360; ++b) {
    if (sums[static_cast<std::size_t>(b)] > best_sum) {
      best_sum = sums[static_cast<std::size_t>(b)];
      best_bin = b;
    }
  }
  // The peak of a flat-topped filtered histogram (every vector in one bin gives 5 equal sums) is
  // the middle of the plateau, not its first bin, which would sit 2 degrees low.
  int run = 1;
  while (run < 360 && sums[static_cast<std::size_t>((best_bin + run) % 360)] == best_sum) ++run;
  r.theta_max_deg = core::wrap360(best_bin + (run - 1) / 2.0 + 0.5);
  double sx = 0.0, sy = 0.0;
  for (std::size_t i = 0; i < vectors.size(); ++i) {
    const double angle = angles[i];
    if (angle < 0.0) continue;
    if (angularDistanceDeg(angle, r.theta_max_deg) > params.tolerance_deg) continue;
    r.is_direction_vector[i] = true;
    ++r.direction_blocks;
    sx += std::cos(angle / core::kRadToDeg);
    sy += std::sin(angle / core::kRadToDeg);
    const cv::Point2d c = vectors[i].centre_px;
    const double phi = angleDeg360(-(c.y - principal_point_px.y), c.x - principal_point_px.x);
    ++r.sector_counts[static_cast<std::size_t>(std::min(7, static_cast<int>(phi / 45.0)))];
  }
  r.direction_deg = r.direction_blocks > 0 ? angleDeg360(sy, sx) : 0.0;
  for (int c : r.sector_counts) r.valid_sectors += c >= params.min_vectors_per_sector ? 1 : 0;
  r.valid = r.valid_sectors >= params.min_valid_sectors;
}

}  // namespace monoalt::vision
