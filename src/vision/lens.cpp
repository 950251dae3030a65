// Brown-Conrady lens distortion and its inverse on single points (no image is remapped).
#include "monoalt/vision/lens.hpp"

#include <cmath>

#include "monoalt/vision/motion_field.hpp"

namespace monoalt::vision {

namespace {

/// Distortion in normalised coordinates: (x, y) on the pinhole plane -> on the distorted one.
cv::Point2d distortNormalised(const std::array<double, 5>& d, double x, double y) {
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  return {x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
          y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y};
}

}  // namespace

bool LensModel::distorted() const {
  for (const double c : dist) {
    if (c != 0.0) return true;
  }
  return false;
}

cv::Point2d LensModel::distort(cv::Point2d pinhole_px) const {
  const cv::Point2d p = distortNormalised(dist, (pinhole_px.x - cx_px) / fx_px, (pinhole_px.y - cy_px) / fy_px);
  return {fx_px * p.x + cx_px, fy_px * p.y + cy_px};
}

cv::Point2d LensModel::undistort(cv::Point2d distorted_px) const {
  const double x0 = (distorted_px.x - cx_px) / fx_px;
  const double y0 = (distorted_px.y - cy_px) / fy_px;
  // OpenCV's iteration x <- (x0 - tangential(x)) / radial(x). It contracts for the distortion of
  // any lens a calibration accepts; cv::undistortPoints stops after 5 rounds, which leaves
  // ~0.01 px at the corners of a strongly distorted lens: here it runs until the step is 1e-12.
  double x = x0, y = y0;
  for (int i = 0; i < 100; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]));
    const double tx = 2.0 * dist[2] * x * y + dist[3] * (r2 + 2.0 * x * x);
    const double ty = dist[2] * (r2 + 2.0 * y * y) + 2.0 * dist[3] * x * y;
    const double nx = (x0 - tx) / radial;
    const double ny = (y0 - ty) / radial;
    const double step = std::abs(nx - x) + std::abs(ny - y);
    x = nx;
    y = ny;
    if (!(step > 1e-12)) break;
  }
  return {fx_px * x + cx_px, fy_px * y + cy_px};
}

void undistortMotion(MotionField& field, const LensModel& lens) {
  if (!lens.distorted()) return;
  for (BlockMotion& b : field.blocks) {
    const cv::Point2d centre = lens.undistort(b.centre_px);
    if (b.status == BlockStatus::trusted) {
      // The vector points from the block in the current frame to its match in the previous one.
      const cv::Point2d match = lens.undistort(b.centre_px + cv::Point2d(b.u_px, b.v_px));
      b.u_px = match.x - centre.x;
      b.v_px = match.y - centre.y;
    }
    b.centre_px = centre;
  }
}

}  // namespace monoalt::vision
