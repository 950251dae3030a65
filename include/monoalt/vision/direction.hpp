// Flying direction from trusted motion vectors (SPEC section 3 step 6, paper section 3.1):
// 1-degree histogram, 5-bin circular mean filter, +-2 degree direction vectors, 8-sector rule.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

struct DirectionParams {
  double tolerance_deg = 2.0;     ///< direction vectors lie within this of theta_max
  int smoothing_bins = 5;         ///< circular mean filter width (odd)
  int min_vectors_per_sector = 2; ///< a sector with at least this many direction vectors is valid
  int min_valid_sectors = 7;      ///< "more than six sectors"
  double min_magnitude_px = 0.5;  ///< shorter vectors have no usable angle and are not binned
};

/// One trusted motion vector: (u, v) in frame pixels, at its block centre (frame pixels).
struct MotionVector {
  double u_px = 0.0;
  double v_px = 0.0;
  cv::Point2d centre_px;
};

/// theta = atan2(-v, u) in [0, 360) degrees (SPEC section 2); 360.0 only within 2.8e-14 degree
/// below the u axis (see direction.cpp).
double vectorAngleDeg(double u_px, double v_px);
/// The smaller angle between two directions, in [0, 180] degrees.
double angularDistanceDeg(double a_deg, double b_deg);

struct DirectionResult {
  bool valid = false;
  double theta_max_deg = 0.0;   ///< histogram peak (bin centre)
  double direction_deg = 0.0;   ///< circular mean angle of the direction vectors
  int direction_blocks = 0;
  int valid_sectors = 0;
  std::array<int, 8> sector_counts{};
  std::vector<bool> is_direction_vector;  ///< per input vector
};

/// `principal_point_px` is the image centre used to split the image into 8 sectors of 45 degrees.
DirectionResult findDirection(const std::vector<MotionVector>& vectors, cv::Point2d principal_point_px,
                              const DirectionParams& params);
/// The same into `out`, reusing its storage (no allocation once it has held as many vectors).
void findDirection(const std::vector<MotionVector>& vectors, cv::Point2d principal_point_px,
                   const DirectionParams& params, DirectionResult& out);

}  // namespace monoalt::vision
