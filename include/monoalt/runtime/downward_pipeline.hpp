// The downward pipeline joined for one stream of frames: field extraction, motion field,
// GPS speed at the pair's mid-time, altitude. Used alike by replay and the daemon. No I/O.
#pragma once

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::runtime {

class DownwardPipeline {
public:
  DownwardPipeline(const Settings& settings, gps::GroundSpeedEstimator speed, altitude::CalibrationTable calibration);

  /// One frame: pairs it with the previous one and returns the altitude sample (invalid for the
  /// first frame, a frame of another size, or a gap longer than max_pair_gap_s).
  altitude::AltitudeSample process(const core::Frame& frame);

  /// Replaces the GPS speed source (the daemon's fixes grow as gpsd delivers them).
  void setSpeed(gps::GroundSpeedEstimator speed) { speed_ = std::move(speed); }

  [[nodiscard]] const vision::MotionField& motion() const { return analyser_.result(); }
  [[nodiscard]] double fieldTime(double frame_utc_s) const;  ///< exposure time of the field used

  double max_pair_gap_s = 0.2;  ///< longer gaps (dropped frames) break the pair

private:
  vision::MotionAnalyser analyser_;
  altitude::AltitudeEstimator estimator_;
  gps::GroundSpeedEstimator speed_;
  vision::FieldParams field_;
  cv::Mat previous_, current_;
  double previous_utc_s_ = core::kNaN;
};

}  // namespace monoalt::runtime
