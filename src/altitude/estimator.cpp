// Eq. 3 with the GPS baseline, then calibration and the altitude filter.
#include "monoalt/altitude/estimator.hpp"

#include <cmath>
#include <sstream>

#include "monoalt/core/units.hpp"

namespace monoalt::altitude {

AltitudeEstimator::AltitudeEstimator(AltitudeParams params, CalibrationTable calibration)
    : params_(params), calibration_(std::move(calibration)), filter_(params.filter) {}

AltitudeSample AltitudeEstimator::noPair(double utc_s, const std::string& reason) {
  AltitudeSample s;
  s.utc_s = utc_s;
  s.reason = reason;
  return s;
}

namespace {

/// For a camera at `attitude` moving horizontally along the image direction `direction_deg`:
/// the fraction of the baseline that lies in the image plane (the rest moves along the optical
/// axis and shifts nothing at the centre), and the cosine of the optical axis' tilt.
struct TiltGeometry {
  double in_plane = 1.0;
  double cos_tilt = 1.0;
};

TiltGeometry tiltGeometry(const vision::Attitude& attitude, double direction_deg) {
  const cv::Matx33d c = vision::downwardCameraToWorld(attitude);  // columns: image x, image y, axis
  const double th = direction_deg * core::kDegToRad;
  const cv::Vec3d x_axis(c(0, 0), c(1, 0), c(2, 0)), y_axis(c(0, 1), c(1, 1), c(2, 1));
  // The horizontal track h whose image, (x_axis . h, y_axis . h), points along (cos th, -sin th).
  const cv::Vec3d g = -std::sin(th) * x_axis - std::cos(th) * y_axis;
  const double gh = std::hypot(g[0], g[1]);
  TiltGeometry t;
  t.cos_tilt = c(2, 2);
  if (!(gh > 0.0)) return t;
  cv::Vec3d h(-g[1] / gh, g[0] / gh, 0.0);
  if (x_axis.dot(h) * std::cos(th) - y_axis.dot(h) * std::sin(th) < 0.0) h = -h;
  t.in_plane = std::hypot(x_axis.dot(h), y_axis.dot(h));
  return t;
}

}  // namespace

AltitudeSample AltitudeEstimator::update(const vision::MotionField& field, double t_previous_s, double t_current_s,
                                         const gps::SpeedSample& speed, const vision::Attitude* attitude) {
  AltitudeSample s;
  s.utc_s = t_current_s;
  s.feature_blocks = field.feature_blocks;
  s.trusted_blocks = field.trusted_blocks;
  s.direction_blocks = field.direction.direction_blocks;
  if (speed.valid) s.speed_mps = speed.speed_mps;
  const double dt_s = t_current_s - t_previous_s;
  TiltGeometry tilt;
  if (field.direction.valid) s.direction_deg = field.direction.direction_deg;
  std::ostringstream why;
  if (!field.direction.valid) {
    why << "direction invalid (" << field.direction.valid_sectors << " valid sectors)";
  } else if (!speed.valid) {
    why << "gps: " << speed.reason;
  } else if (speed.speed_mps < params_.min_speed_mps) {
    why << "speed " << speed.speed_mps << " m/s below " << params_.min_speed_mps;
  } else if (!(dt_s > 0.0)) {
    why << "frame time not increasing";
  } else {
    const DisparityResult d = estimateDisparity(field, params_.principal_point_px, params_.disparity, disparity_workspace_);
    if (!d.valid) {
      why << "disparity invalid (" << d.inliers << " inliers)";
    } else {
      s.disparity_px = d.disparity_px;
      s.baseline_m = speed.speed_mps * dt_s;
      const double h_eq3 = params_.focal_length_px * s.baseline_m / d.disparity_px;  // eq. 3
      // A tilted camera sees only the in-plane part of the baseline: depth = f b_in_plane / d.
      if (attitude) tilt = tiltGeometry(*attitude, s.direction_deg);
      s.attitude_known = attitude != nullptr;
      s.altitude_raw_m = calibration_.apply(s.baseline_m, h_eq3) * tilt.in_plane;
      s.valid = std::isfinite(s.altitude_raw_m) && s.altitude_raw_m > 0.0;
      if (!s.valid) {
        why << "altitude not finite";
      } else if (s.altitude_raw_m < params_.min_altitude_m || s.altitude_raw_m > params_.max_altitude_m) {
        s.valid = false;
        why << "altitude implausible (" << s.altitude_raw_m << " m outside [" << params_.min_altitude_m << ", "
            << params_.max_altitude_m << "] m: disparity " << s.disparity_px << " px for a " << s.baseline_m
            << " m baseline)";
      }
    }
  }
  s.reason = why.str();
  if (s.valid) {
    s.altitude_m = filter_.update(t_current_s, s.altitude_raw_m).altitude_m;
    s.height_m = s.altitude_m * tilt.cos_tilt;
  }
  return s;
}

}  // namespace monoalt::altitude
