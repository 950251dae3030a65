// Disparity of the frame pair from the direction vectors (SPEC section 3 step 7): a robust plane
// d(x, y) = a + b x + c y evaluated at the principal point (default), or the paper's low quantile.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/vision/motion_field.hpp"

namespace monoalt::altitude {

enum class DisparityModel {
  plane,      ///< d = a + b x + c y: exact for flat ground
  quadratic,  ///< plus x^2, xy, y^2: follows curved ground (hills, valleys) under the image
  paper       ///< the paper's low quantile of the magnitudes
};

struct DisparityParams {
  DisparityModel model = DisparityModel::quadratic;  // plane fails on curved ground: docs/accuracy.md
  double quantile = 0.2;         ///< paper model: quantile of the along-track magnitudes
  int irls_iterations = 10;      ///< plane model: Tukey-biweight reweighting rounds
  double tukey_c = 4.685;        ///< biweight cut-off, in robust sigmas
  double min_scale_px = 0.02;    ///< floor of the robust residual scale
  int min_vectors = 6;
};

struct DisparityResult {
  bool valid = false;
  double disparity_px = 0.0;     ///< along-track shift at the principal point, frame pixels
  int inliers = 0;               ///< vectors with non-zero final weight
  double residual_scale_px = 0.0;
  double a = 0.0, b = 0.0, c = 0.0;  ///< d = a + b (x - cx) + c (y - cy) (+ quadratic terms)
};

/// Along-track magnitude of a vector for flying direction theta (SPEC section 2 angles).
double alongTrackPx(double u_px, double v_px, double direction_deg);

/// Scratch space of estimateDisparity, reused from pair to pair (no allocation once warm).
struct DisparityWorkspace {
  std::vector<double> mags, xs, ys, weights, scratch, design;
};

/// Uses the direction vectors of `field` (field.direction must be valid).
DisparityResult estimateDisparity(const vision::MotionField& field, cv::Point2d principal_point_px,
                                  const DisparityParams& params, DisparityWorkspace& workspace);
/// The same with a workspace of its own.
DisparityResult estimateDisparity(const vision::MotionField& field, cv::Point2d principal_point_px,
                                  const DisparityParams& params);

}  // namespace monoalt::altitude
