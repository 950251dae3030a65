// Downward pipeline: keeps the previous field and pairs each frame with it.
#include "monoalt/runtime/downward_pipeline.hpp"

#include <cmath>

#include "monoalt/core/time.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::runtime {

DownwardPipeline::DownwardPipeline(const Settings& settings, gps::GroundSpeedEstimator speed,
                                   altitude::CalibrationTable calibration)
    : analyser_(settings.motion),
      estimator_(settings.altitude, std::move(calibration)),
      speed_(std::move(speed)),
      field_(settings.motion.field) {}

double DownwardPipeline::fieldTime(double frame_utc_s) const {
  // Frame timestamps are the first (top) field's exposure; the bottom field comes one field later.
  return frame_utc_s + (vision::rowOffset(field_) == 1 ? core::kNtscFieldPeriod_s : 0.0);
}

altitude::AltitudeSample DownwardPipeline::process(const core::Frame& frame) {
  vision::extractField(frame.image, field_, current_);
  const double t = fieldTime(frame.utc_s);
  altitude::AltitudeSample s;
  if (previous_.empty()) {
    s = estimator_.noPair(frame.utc_s, "first frame");
  } else if (previous_.size() != current_.size()) {
    s = estimator_.noPair(frame.utc_s, "frame size changed");
  } else if (!(t > previous_utc_s_) || t - previous_utc_s_ > max_pair_gap_s) {
    s = estimator_.noPair(frame.utc_s, "gap between frames");
  } else {
    const vision::MotionField& motion = analyser_.analyse(previous_, current_);
    const gps::SpeedSample speed = speed_.speedAt(0.5 * (previous_utc_s_ + t));
    s = estimator_.update(motion, previous_utc_s_, t, speed);
    s.utc_s = frame.utc_s;
  }
  std::swap(previous_, current_);
  previous_utc_s_ = t;
  return s;
}

}  // namespace monoalt::runtime
