// The calibration table of SPEC section 6 (paper section 4) from image pairs of targets at known
// distances: each pair is measured as the downward pipeline measures a flight pair (motion field,
// direction, disparity, eq. 3) and gives one row baseline_m, detected_m, actual_m. No I/O.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::calib {

/// One line of a pairs file: two images of a target `actual_m` away, taken `baseline_m` apart.
struct TargetPair {
  std::string first, second;  ///< image paths as written (relative ones: to the pairs file)
  double baseline_m = 0.0;
  double actual_m = 0.0;
  int line = 0;  ///< in the pairs file, for messages
};

/// Parses CSV with header "first,second,baseline_m,actual_m". Throws std::invalid_argument whose
/// message is one line starting "<source>:<line>: ".
std::vector<TargetPair> parsePairsCsv(std::string_view text, const std::string& source);

struct PairMeasurement {
  bool valid = false;
  std::string why;            ///< when not valid: what the pair lacked
  double disparity_px = 0.0;  ///< at the principal point, frame pixels
  double detected_m = 0.0;    ///< eq. 3: f b / d
};

/// Measures a pair: `first` is the earlier (previous) view, both grid images (extractField).
PairMeasurement measurePair(const cv::Mat& first, const cv::Mat& second, double baseline_m,
                            const vision::MotionParams& motion, const altitude::DisparityParams& disparity,
                            double focal_length_px, cv::Point2d principal_point_px);

}  // namespace monoalt::calib
