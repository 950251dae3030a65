// Downward pipeline: keeps the previous field and pairs each frame with it.
#include "monoalt/session/downward_pipeline.hpp"

#include <cmath>
#include <optional>
#include <utility>

#include "monoalt/core/time.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::session {

namespace {
// How long a skyline fix or a measured rotation rate counts as recent knowledge of the attitude.
constexpr double kBlindMemory_s = 1.0;
// Skyline fixes within that time (of ~60 frames) that make the skyline "working" there.
constexpr int kWorkingFixes = 10;
// The visual gyro's yaw grows less certain with the change: on simulated flights it read the yaw
// 4-14 % low, and at 2-5 deg/s it was worse than the vectors' (a view panned rather than
// rotated, in part). Its sigma for a pair grows by this times the change: at 0.3 deg/s the two
// are averaged, at a few degrees a second the vectors' own yaw dominates (a trial's flights:
// never more than 0.004 deg/s worse than the vectors alone in median, better in p95).
constexpr double kGyroYawScaleError = 0.5;

/// altitude.csv's yaw_source: how the yaw removed from a compensated pair was measured.
const char* yawSource(const vision::CompensationResult& c, bool estimate_yaw, bool autopilot) {
  if (autopilot && c.roll_pitch) return "autopilot";
  if (!estimate_yaw) return "none";
  switch (c.yaw_prior) {
    case vision::CompensationResult::Prior::fused: return "fused";
    case vision::CompensationResult::Prior::refused: return "vectors_not_gyro";
    case vision::CompensationResult::Prior::alone: return "gyro";
    case vision::CompensationResult::Prior::none: break;
  }
  return std::isfinite(c.vector_yaw_deg) ? "vectors" : "none";
}

// The least error either rotation is credited with: a fit to a perfectly smooth track has almost
// no residual, and one source must not take all the weight on that alone (0.0005 degree is
// 0.007 px on the downward camera).
constexpr double kMinRotationError_deg = 0.0005;

// Neither fit's residuals show every error of its rotation: the gyro's roll and pitch changes
// are off by a few percent in scale (1-2 % low on a trial's clean-horizon flight), the skyline's
// by more where its line is not a clean horizon (a shoreline beside the sea line, haze), errors
// that stay smooth over the fit. Each source's error for a pair grows by its share of the change.
// Measured on seventeen simulated flights, nine where the sources differ (docs/attitude.md):
// against gyro first, the altitude's p95 is lower on seven (by 2-12 %), equal on one, 3 % higher
// on one; the median lower on six (3-18 %), 8-21 % higher on three (the sea-and-island views
// and a level road flight, where the skyline's rotation is the poorer).
constexpr double kGyroScaleError = 0.05;
constexpr double kSkylineScaleError = 0.1;

/// The change of one axis between the fields from the skyline and from the gyro, weighted by
/// their inverse variances; the gyro's where either error is unknown (a fit through its fixes).
double fuseChange(double sky_change, double sky_error, double gyro_change, double gyro_error) {
  if (!std::isfinite(sky_error) || !std::isfinite(gyro_error)) return gyro_change;
  const double ws = 1.0 / std::pow(std::max(sky_error, kMinRotationError_deg), 2.0);
  const double wg = 1.0 / std::pow(std::max(gyro_error, kMinRotationError_deg), 2.0);
  return (ws * sky_change + wg * gyro_change) / (ws + wg);
}

/// RotationSource::fused: the rotation between the fields from both, at the skyline's attitude.
std::pair<vision::Attitude, vision::Attitude> fuseRotations(const vision::Attitude& a0, const vision::Attitude& a1,
                                                            const vision::RotationError& sky_error,
                                                            const std::pair<vision::Attitude, vision::Attitude>& turned,
                                                            const vision::RotationError& gyro_error) {
  vision::Attitude r0 = a1;
  const double gr = turned.second.roll_deg - turned.first.roll_deg;
  const double gp = turned.second.pitch_deg - turned.first.pitch_deg;
  const double sr = a1.roll_deg - a0.roll_deg, sp = a1.pitch_deg - a0.pitch_deg;
  r0.roll_deg -= fuseChange(sr, std::hypot(sky_error.roll_deg, kSkylineScaleError * sr), gr,
                            std::hypot(gyro_error.roll_deg, kGyroScaleError * gr));
  r0.pitch_deg -= fuseChange(sp, std::hypot(sky_error.pitch_deg, kSkylineScaleError * sp), gp,
                             std::hypot(gyro_error.pitch_deg, kGyroScaleError * gp));
  return {r0, a1};
}
}  // namespace

DownwardPipeline::DownwardPipeline(const SessionSettings& settings, gps::GroundSpeedEstimator speed,
                                   altitude::CalibrationTable calibration, vision::PartsExecutor executor)
    : analyser_(settings.motion),
      estimator_(settings.altitude, std::move(calibration)),
      speed_(std::move(speed)),
      field_(settings.motion.field),
      attitude_(settings.attitude),
      camera_{settings.down.focal_length_px, settings.down.principal_point_px} {
  if (executor) analyser_.setExecutor(settings.motion.threads, std::move(executor));
}

double DownwardPipeline::attitudeLag() const {
  if (attitude_.mode == AttitudeSettings::Mode::mavlink) return fieldTime(0.0);  // the sample after the second field
  if (attitude_.mode != AttitudeSettings::Mode::skyline) return 0.0;
  // The fix that covers the second field: the first forward field after it.
  return attitude_.wait == AttitudeSettings::Wait::window ? attitude_.smoothing.half_window_s : fieldTime(0.0);
}

double DownwardPipeline::fieldTime(double frame_utc_s) const {
  // Frame timestamps are the first (top) field's exposure; the bottom field comes one field later.
  return frame_utc_s + (vision::rowOffset(field_) == 1 ? core::kNtscFieldPeriod_s : 0.0);
}

altitude::AltitudeSample DownwardPipeline::process(const core::Frame& frame, const vision::AttitudeHistory* attitude,
                                                   const vision::AttitudeHistory* gyro,
                                                   const AutopilotAttitudeTrack* autopilot) {
  used_autopilot_ = false;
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
    // A copy that keeps its capacity frame to frame: compensation edits the vectors.
    motion_ = analyser_.analyse(previous_, current_);
    vision::MotionField& motion = motion_;
    const gps::SpeedSample speed = speed_.speedAt(0.5 * (previous_utc_s_ + t));
    // The skyline's roll and pitch at the two field times (absolute: they enter the geometry);
    // the rotation between the fields from it or from the gyro's track (relative: only the
    // rotation is removed, the geometry stays level).
    std::optional<vision::Attitude> a0, a1;
    std::optional<std::pair<vision::Attitude, vision::Attitude>> rotation;
    compensation_result_ = {};
    const bool from_autopilot = attitude_.mode == AttitudeSettings::Mode::mavlink;
    if (from_autopilot && autopilot) {
      // The autopilot's attitude, absolute in roll and pitch (its own horizon: no level to learn)
      // and with its yaw. Without it the pair is measured as with compensation off, not even yaw
      // removed: never worse than ignoring the autopilot.
      if (const auto both = autopilot->between(previous_utc_s_, t)) {
        a1 = both->second;
        vision::CompensationParams c = attitude_.compensation;
        c.yaw_from_attitude = true;
        compensation_result_ =
            vision::compensateRotation(motion, &both->first, &both->second, camera_, analyser_.params().direction, c);
        used_autopilot_ = true;
      }
    }
    if (attitude_.mode == AttitudeSettings::Mode::skyline) {
      vision::RotationError sky_error, gyro_error;
      if (attitude) {
        if (const auto both = attitude->between(previous_utc_s_, t, &sky_error)) {
          // The attitude is measured from the skyline's level-flight position, for the rotation
          // homography as for the geometry's tilt: a skyline that sits off the centre for good
          // (a shore, a tree line, the mounting) is not pitch. One level for both field times,
          // so the rotation between them, a difference, is untouched.
          a0 = both->first;
          a1 = both->second;
          a0->pitch_deg -= level_pitch_deg_;
          a1->pitch_deg -= level_pitch_deg_;
        }
      }
      std::optional<std::pair<vision::Attitude, vision::Attitude>> turned;
      std::optional<vision::YawPrior> yaw_prior;
      if (gyro) {
        if (const auto both = gyro->between(previous_utc_s_, t, &gyro_error)) {
          // The gyro's yaw change too, where its track saw yaw: fused with the vectors' own. Its
          // sigma grows with the change (kGyroYawScaleError), so a scale error of the gyro
          // cannot pull a fast turn's yaw off the vectors'.
          const double yaw_change = both->second.yaw_deg - both->first.yaw_deg;
          if (std::isfinite(yaw_change) && attitude_.gyro_yaw_sigma_deg > 0.0) {
            yaw_prior = vision::YawPrior{yaw_change, std::hypot(attitude_.gyro_yaw_sigma_deg,
                                                                 kGyroYawScaleError * yaw_change)};
          }
          vision::Attitude r0;
          r0.roll_deg = both->first.roll_deg - both->second.roll_deg;
          r0.pitch_deg = both->first.pitch_deg - both->second.pitch_deg;
          // At the skyline's attitude where it has one: the homography depends on it a little.
          vision::Attitude r1 = a1 ? *a1 : vision::Attitude{};
          r0.roll_deg += r1.roll_deg;
          r0.pitch_deg += r1.pitch_deg;
          turned = std::make_pair(r0, r1);
        }
      }
      // Both sources: fused, or the one rotation_source puts first; one source: that one.
      const auto source = attitude_.rotation_source;
      const bool skyline = a0 && a1;
      if (skyline && turned && source == AttitudeSettings::RotationSource::fused) {
        rotation = fuseRotations(*a0, *a1, sky_error, *turned, gyro_error);
      } else if (skyline && (!turned || source == AttitudeSettings::RotationSource::skyline)) {
        rotation = std::make_pair(*a0, *a1);
      } else if (turned) {
        rotation = turned;
      }
      compensation_result_ = vision::compensateRotation(
          motion, rotation ? &rotation->first : nullptr, rotation ? &rotation->second : nullptr, camera_,
          analyser_.params().direction, attitude_.compensation, yaw_prior ? &*yaw_prior : nullptr);
    }
    // No skyline attitude for this pair although a forward camera is there (its first frames, a
    // dropout, fog). By default the pair is measured as level (yaw removed), never worse than no
    // compensation at all. The rule before issue 13 (`withhold`) gave it no altitude around a
    // pair the skyline did cover or after a fast rotation.
    const bool blind = attitude != nullptr && attitude_.mode == AttitudeSettings::Mode::skyline && !rotation;
    if (blind && attitude_.without_skyline == AttitudeSettings::WithoutSkyline::withhold) {
      const bool was_turning = t - last_rate_utc_s_ <= kBlindMemory_s &&
                               !(last_rate_deg_s_ <= attitude_.max_rate_without_skyline_deg_s);
      if (was_turning || attitude->fixesNear(t, kBlindMemory_s) >= kWorkingFixes) {
        s = estimator_.noPair(frame.utc_s, "no skyline attitude for the pair");
        std::swap(previous_, current_);
        previous_utc_s_ = t;
        return s;
      }
    }
    if (a1) {
      const double dt = t - previous_utc_s_;
      last_rate_deg_s_ = std::max(std::abs(compensation_result_.roll_change_deg),
                                  std::abs(compensation_result_.pitch_change_deg)) / dt;
      last_rate_utc_s_ = t;
    }
    // The skyline's a1 is already measured from its level (above); the autopilot's is absolute.
    s = estimator_.update(motion, previous_utc_s_, t, speed, a1 ? &*a1 : nullptr);
    s.utc_s = frame.utc_s;
    if (attitude_.mode == AttitudeSettings::Mode::skyline || used_autopilot_) {
      const double dt = t - previous_utc_s_;
      const vision::CompensationResult& c = compensation_result_;
      s.roll_rate_deg_s = c.roll_pitch ? c.roll_change_deg / dt : core::kNaN;
      s.pitch_rate_deg_s = c.roll_pitch ? c.pitch_change_deg / dt : core::kNaN;
      s.yaw_rate_deg_s = attitude_.compensation.estimate_yaw || used_autopilot_ ? c.yaw_change_deg / dt : core::kNaN;
      s.yaw_source = yawSource(c, attitude_.compensation.estimate_yaw, used_autopilot_);
    }
  }
  std::swap(previous_, current_);
  previous_utc_s_ = t;
  return s;
}

}  // namespace monoalt::session
