// Eq. 3 with the GPS baseline, then calibration and the altitude filter.
#include "monoalt/altitude/estimator.hpp"

#include <cmath>
#include <sstream>

namespace monoalt::altitude {

AltitudeEstimator::AltitudeEstimator(AltitudeParams params, CalibrationTable calibration)
    : params_(params), calibration_(std::move(calibration)), filter_(params.filter) {}

AltitudeSample AltitudeEstimator::noPair(double utc_s, const std::string& reason) {
  AltitudeSample s;
  s.utc_s = utc_s;
  s.reason = reason;
  return s;
}

AltitudeSample AltitudeEstimator::update(const vision::MotionField& field, double t_previous_s, double t_current_s,
                                         const gps::SpeedSample& speed) {
  AltitudeSample s;
  s.utc_s = t_current_s;
  s.feature_blocks = field.feature_blocks;
  s.trusted_blocks = field.trusted_blocks;
  s.direction_blocks = field.direction.direction_blocks;
  if (speed.valid) s.speed_mps = speed.speed_mps;
  const double dt_s = t_current_s - t_previous_s;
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
    const DisparityResult d = estimateDisparity(field, params_.principal_point_px, params_.disparity);
    if (!d.valid) {
      why << "disparity invalid (" << d.inliers << " inliers)";
    } else {
      s.disparity_px = d.disparity_px;
      s.baseline_m = speed.speed_mps * dt_s;
      const double h_eq3 = params_.focal_length_px * s.baseline_m / d.disparity_px;  // eq. 3
      s.altitude_raw_m = calibration_.apply(s.baseline_m, h_eq3);
      s.valid = std::isfinite(s.altitude_raw_m) && s.altitude_raw_m > 0.0;
      if (!s.valid) why << "altitude not finite";
    }
  }
  s.reason = why.str();
  if (s.valid) {
    s.altitude_m = filter_.update(t_current_s, s.altitude_raw_m).altitude_m;
  }
  return s;
}

}  // namespace monoalt::altitude
