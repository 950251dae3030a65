// Lens distortion of a camera (the Brown-Conrady model of OpenCV's calib3d): moves block centres
// and their matches to where a pinhole camera would have seen them (SPEC section 6).
#pragma once

#include <array>

#include <opencv2/core.hpp>

namespace monoalt::vision {

struct MotionField;

/// Camera matrix [fx 0 cx; 0 fy cy; 0 0 1] and distortion (k1, k2, p1, p2, k3), frame pixels, as
/// cv::calibrateCamera gives them. Zero coefficients: a pinhole camera, nothing to correct.
struct LensModel {
  double fx_px = 800.0, fy_px = 800.0, cx_px = 319.5, cy_px = 239.5;
  std::array<double, 5> dist{};  ///< k1, k2, p1, p2, k3

  [[nodiscard]] bool distorted() const;
  /// Where the lens puts the point a pinhole camera with this matrix sees at `pinhole_px`.
  [[nodiscard]] cv::Point2d distort(cv::Point2d pinhole_px) const;
  /// The inverse of distort() (fixed-point iteration, as cv::undistortPoints, run until it
  /// settles): back to pixel coordinates through the same camera matrix (P = K).
  [[nodiscard]] cv::Point2d undistort(cv::Point2d distorted_px) const;
};

/// Moves every block centre of `field` to its undistorted position and replaces each vector by
/// the difference of the undistorted match and centre. Nothing changes when !lens.distorted().
void undistortMotion(MotionField& field, const LensModel& lens);

}  // namespace monoalt::vision
