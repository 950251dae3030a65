// Altitude of one frame pair: disparity, GPS baseline, eq. 3, calibration table, filter.
#pragma once

#include <string>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/altitude/disparity.hpp"
#include "monoalt/altitude/filter.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/vision/attitude.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::altitude {

struct AltitudeParams {
  DisparityParams disparity;
  FilterParams filter;
  double focal_length_px = 800.0;              ///< f / W_pixel of eq. 3, full-frame pixels
  cv::Point2d principal_point_px{319.5, 239.5};
  double min_speed_mps = 3.0;                  ///< below this the baseline is too short to trust
  /// An altitude outside [min, max] is implausible for the aircraft (issue 14): a disparity far
  /// too small for the GPS baseline (a speed wrong by a factor) reads as kilometres. Never valid.
  double min_altitude_m = 1.0;
  double max_altitude_m = 1000.0;
};

/// One row of altitude.csv (SPEC section 8), plus the reason when invalid.
struct AltitudeSample {
  double utc_s = core::kNaN;       ///< the current frame's time
  bool valid = false;
  double direction_deg = core::kNaN;
  int feature_blocks = 0;
  int trusted_blocks = 0;
  int direction_blocks = 0;
  double disparity_px = core::kNaN;
  double speed_mps = core::kNaN;
  double baseline_m = core::kNaN;
  double altitude_raw_m = core::kNaN;  ///< eq. 3 then the calibration table, before the filter
  double altitude_m = core::kNaN;      ///< filtered
  std::string reason;                  ///< empty when valid
  // Attitude (beyond SPEC section 8's columns; issue 6).
  double height_m = core::kNaN;        ///< filtered, vertically: altitude_m * cos(tilt of the optical axis)
  bool attitude_known = false;         ///< roll and pitch (the skyline's or the autopilot's) entered the geometry
  double roll_rate_deg_s = core::kNaN;  ///< rotation removed from the vectors (NaN: none)
  double pitch_rate_deg_s = core::kNaN;
  double yaw_rate_deg_s = core::kNaN;
  /// How the yaw removed was measured (altitude.csv's yaw_source): none, vectors (the downward
  /// vectors alone), fused (the vectors and the forward camera's gyro averaged), vectors_not_gyro
  /// (the two disagreed: the vectors'), gyro (too few vectors: the gyro's alone), autopilot.
  const char* yaw_source = "none";
};

class AltitudeEstimator {
public:
  AltitudeEstimator(AltitudeParams params, CalibrationTable calibration);

  /// `field` from MotionAnalyser on the pair (t_previous_s, t_current_s), which are the
  /// exposure times of the two fields used; `speed` sampled at their mid-time.
  /// `attitude`: the aircraft's roll and pitch at the current field when known (the skyline);
  /// then the altitude is the depth along the tilted optical axis (SPEC section 8) and height_m
  /// the vertical height, else both are eq. 3 as for a level camera.
  AltitudeSample update(const vision::MotionField& field, double t_previous_s, double t_current_s,
                        const gps::SpeedSample& speed, const vision::Attitude* attitude = nullptr);
  /// A frame that has no pair (the first frame, or after a gap).
  AltitudeSample noPair(double utc_s, const std::string& reason);

  [[nodiscard]] const AltitudeParams& params() const { return params_; }

private:
  AltitudeParams params_;
  CalibrationTable calibration_;
  AltitudeFilter filter_;
  DisparityWorkspace disparity_workspace_;
};

}  // namespace monoalt::altitude
