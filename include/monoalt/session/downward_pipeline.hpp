// The downward pipeline joined for one stream of frames: field extraction, motion field,
// GPS speed at the pair's mid-time, altitude. Owned by the FlightSession. No I/O, no threads.
#pragma once

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/session/autopilot_attitude.hpp"
#include "monoalt/session/settings.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::session {

class DownwardPipeline {
public:
  /// With settings.motion.threads > 1 and an `executor` (the caller's threads, e.g.
  /// runtime::PartsPool), the blocks of a pair are split into that many parts; the result is bit
  /// for bit that of one thread.
  DownwardPipeline(const SessionSettings& settings, gps::GroundSpeedEstimator speed,
                   altitude::CalibrationTable calibration, vision::PartsExecutor executor = {});

  /// One frame: pairs it with the previous one and returns the altitude sample (invalid for the
  /// first frame, a frame of another size, or a gap longer than max_pair_gap_s). With attitude
  /// compensation on, `attitude` gives the skyline's roll and pitch at the two field times and
  /// `gyro` the visual gyro's track; the rotation between the fields comes from one of them
  /// (AttitudeSettings::rotation_source first), the tilted geometry from the skyline only. Neither
  /// near the pair: roll and pitch are not removed, yaw still is, and the sample says so.
  /// With AttitudeSettings::Mode::mavlink, `autopilot` alone gives the attitude at the two field
  /// times (roll, pitch and yaw; the geometry tilts by its roll and pitch); a pair it does not
  /// cover is measured exactly as with compensation off.
  altitude::AltitudeSample process(const core::Frame& frame, const vision::AttitudeHistory* attitude = nullptr,
                                   const vision::AttitudeHistory* gyro = nullptr,
                                   const AutopilotAttitudeTrack* autopilot = nullptr);

  /// The skyline pitch of level flight (a terrain skyline or the mounting): subtracted from the
  /// attitude's pitch for the tilted geometry only.
  void setLevelPitch(double level_pitch_deg) { level_pitch_deg_ = level_pitch_deg; }

  /// Replaces the GPS speed source.
  void setSpeed(gps::GroundSpeedEstimator speed) { speed_ = std::move(speed); }
  /// The GPS speed source, which a live session extends as the receiver's fixes come.
  [[nodiscard]] gps::GroundSpeedEstimator& speed() { return speed_; }
  [[nodiscard]] const gps::GroundSpeedEstimator& speed() const { return speed_; }

  /// With attitude compensation, process() is final for a frame once the skyline history holds
  /// a fix later than the frame's time plus this (its second field's time, or the fit's
  /// half-window with AttitudeSettings::Wait::window): the FlightSession holds the frame until then.
  [[nodiscard]] double attitudeLag() const;
  [[nodiscard]] bool waitsForAttitude() const { return attitude_.mode == AttitudeSettings::Mode::skyline; }
  /// The last pair was compensated with the autopilot's attitude (Mode::mavlink).
  [[nodiscard]] bool usedAutopilot() const { return used_autopilot_; }
  [[nodiscard]] const vision::CompensationResult& compensation() const { return compensation_result_; }

  /// The last pair's motion field, after attitude compensation when it is on.
  [[nodiscard]] const vision::MotionField& motion() const { return motion_; }
  [[nodiscard]] double fieldTime(double frame_utc_s) const;  ///< exposure time of the field used

  double max_pair_gap_s = 0.2;  ///< longer gaps (dropped frames) break the pair

private:
  vision::MotionAnalyser analyser_;
  altitude::AltitudeEstimator estimator_;
  gps::GroundSpeedEstimator speed_;
  vision::FieldParams field_;
  AttitudeSettings attitude_;
  vision::DownwardCamera camera_;
  vision::CompensationResult compensation_result_;
  vision::MotionField motion_;
  double level_pitch_deg_ = 0.0;
  bool used_autopilot_ = false;
  double last_rate_deg_s_ = core::kNaN;  ///< largest roll/pitch rate of the last pair with skyline attitude
  double last_rate_utc_s_ = core::kNaN;
  cv::Mat previous_, current_;
  double previous_utc_s_ = core::kNaN;
};

}  // namespace monoalt::session
