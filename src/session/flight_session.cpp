// FlightSession: the order in which frames are measured, and the control inputs they give.
#include "monoalt/session/flight_session.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace monoalt::session {

bool downFrameReady(double down_utc_s, double lag_s, double latest_forward_utc_s, double now_utc_s) {
  // Every comparison with a NaN is false: no forward frame yet, or no clock, keeps it held.
  return latest_forward_utc_s > down_utc_s + lag_s || now_utc_s >= down_utc_s + lag_s + kMaxAttitudeHold_s;
}

namespace {

/// The fit of the attitude history for the session's wait: a pair measured at the first forward
/// field after it can only have one fix after its middle.
vision::AttitudeSmoothingParams smoothingFor(const AttitudeSettings& a) {
  vision::AttitudeSmoothingParams p = a.smoothing;
  if (a.wait == AttitudeSettings::Wait::frame) p.min_fixes_after = 1;
  return p;
}

}  // namespace

double LevelReference::level(double utc_s, double pitch_deg) {
  if (!(time_s_ > 0.0)) return 0.0;
  // The mean of every fix so far until they span time_s, an exponential average after that: a
  // short flight's level is its mean pitch, not its first fix.
  ++count_;
  const double since = std::isfinite(utc_s_) && utc_s > utc_s_ ? utc_s - utc_s_ : 0.0;
  const double gain = std::max(1.0 / static_cast<double>(count_), 1.0 - std::exp(-since / time_s_));
  level_deg_ = count_ == 1 ? pitch_deg : level_deg_ + gain * (pitch_deg - level_deg_);
  if (!std::isfinite(utc_s_) || utc_s > utc_s_) utc_s_ = utc_s;
  return level_deg_;
}

FlightSession::FlightSession(const SessionSettings& settings, bool has_forward, gps::GroundSpeedEstimator speed,
                             altitude::CalibrationTable calibration, vision::PartsExecutor executor)
    : settings_(settings),
      has_forward_(has_forward),
      vertical_height_(settings.attitude.control_height == AttitudeSettings::ControlHeight::vertical),
      down_(settings, std::move(speed), std::move(calibration), std::move(executor)),
      forward_(settings),
      attitude_(smoothingFor(settings.attitude)),
      gyro_history_(smoothingFor(settings.attitude)),
      level_(settings.attitude.level_time_s),
      supervisor_(settings.control),
      spare_speed_({}, settings.speed),
      last_tick_utc_s_(-std::numeric_limits<double>::infinity()),
      latest_forward_utc_s_(core::kNaN) {
  // With attitude compensation a downward frame waits for the skyline fixes up to attitudeLag()
  // after it; without a forward camera there is nothing to wait for.
  holds_ = has_forward_ && down_.waitsForAttitude();
  lag_s_ = holds_ ? down_.attitudeLag() : 0.0;
  // With the autopilot's attitude a downward frame waits for its sample after the second field
  // while that stream is live (autopilotFrameReady), forward camera or not.
  autopilot_mode_ = settings.attitude.mode == AttitudeSettings::Mode::mavlink;
  if (autopilot_mode_) {
    holds_ = true;
    lag_s_ = down_.attitudeLag();
  }
}

bool FlightSession::downReady(const core::Frame& d, double now_utc_s) const {
  if (autopilot_mode_) return autopilotFrameReady(d.utc_s + lag_s_, autopilot_.latestUtc(), now_utc_s);
  return downFrameReady(d.utc_s, lag_s_, latest_forward_utc_s_, now_utc_s);
}

void FlightSession::onAutopilotAttitude(const AutopilotAttitude& a) {
  autopilot_.add(a);
  if (autopilot_mode_) releaseHeld([&](const core::Frame& d) { return downReady(d, core::kNaN); });
}

void FlightSession::goLive() {
  if (live_gps_) return;
  live_gps_ = true;
  down_.setSpeed(gps::GroundSpeedEstimator({}, settings_.speed));
  spare_speed_ = gps::GroundSpeedEstimator({}, settings_.speed);
  pipeline_has_live_ = true;
}

gps::GroundSpeedEstimator& FlightSession::liveSpeed() { return pipeline_has_live_ ? down_.speed() : spare_speed_; }

const gps::GroundSpeedEstimator& FlightSession::liveSpeed() const {
  return pipeline_has_live_ ? down_.speed() : spare_speed_;
}

void FlightSession::measureDown(const core::Frame& frame) {
  const altitude::AltitudeSample s =
      down_.process(frame, has_forward_ ? &attitude_ : nullptr, has_forward_ ? &gyro_history_ : nullptr, &autopilot_);
  if (s.valid) {
    input_.altitude_m = vertical_height_ ? s.height_m : s.altitude_m;
    input_.altitude_utc_s = s.utc_s;
    altitude_reason_.clear();
  } else {
    altitude_reason_ = s.reason;
  }
  if (listener_) listener_->altitudeMeasured(frame, s, down_.motion());
}

template <typename Ready>
void FlightSession::releaseHeld(Ready ready) {
  while (!held_.empty() && ready(held_.front())) {
    // Out of the queue first: the listener may tick, and a frame is measured once.
    const core::Frame frame = std::move(held_.front());
    held_.pop_front();
    measureDown(frame);
  }
}

void FlightSession::onDownFrame(const core::Frame& frame) {
  if (held_.empty() && (!holds_ || (forward_ended_ && !autopilot_mode_) || downReady(frame, core::kNaN))) {
    measureDown(frame);
  } else {
    held_.push_back(frame);  // behind older held frames: measured in time order
  }
}

void FlightSession::onForwardFrame(const core::Frame& frame) {
  latest_forward_utc_s_ = frame.utc_s;
  const SkylineSample k = forward_.process(frame);
  if (k.result.valid) {
    input_.roll_deg = k.result.roll_deg;
    input_.roll_utc_s = k.field_utc_s;
  }
  if (const auto fix = skylineAttitude(k, settings_.forward.focal_length_px, settings_.attitude.forward_mount_pitch_deg)) {
    // The learned level: a skyline that is not the true horizon (a tree line, a ridge) sits off
    // the centre for good, and that offset must not tilt the geometry.
    down_.setLevelPitch(level_.level(fix->utc_s, fix->pitch_deg));
    attitude_.add(*fix);
  }
  addGyro(k);
  if (listener_) listener_->skylineMeasured(frame, k);
  // Then the held downward frames this frame makes final: its own fix may be the one they need.
  if (!autopilot_mode_) releaseHeld([&](const core::Frame& d) { return downReady(d, core::kNaN); });
}

void FlightSession::addGyro(const SkylineSample& k) {
  const vision::GyroResult& g = k.gyro;
  const auto restart = [&] {
    gyro_history_ = vision::AttitudeHistory(attitude_.params());
    gyro_track_ = {};
  };
  // A gap in the gyro's track (a field it could not register): the next valid rotation starts a
  // new track at its previous field, so the fit of a pair never spans a gap.
  if (!g.roll_pitch_valid) {
    restart();
    gyro_track_utc_s_ = core::kNaN;
    return;
  }
  if (!(g.previous_utc_s == gyro_track_utc_s_)) {
    restart();
    gyro_history_.add({g.previous_utc_s, 0.0, 0.0, 0.0});
  }
  // The body-axis rotation as Euler-angle changes at the attitude the skyline last gave (level
  // without one): what the compensation's homography is built from.
  const double roll = std::isfinite(input_.roll_deg) ? input_.roll_deg : 0.0;
  const vision::EulerChange e = vision::eulerChange(roll, 0.0, g.rotation);
  gyro_track_.roll_deg += e.roll_deg;
  gyro_track_.pitch_deg += e.pitch_deg;
  // Yaw only while every field of the track saw it (a straight horizon alone cannot: degenerate);
  // once lost it stays NaN until the track restarts, so a pair's yaw never spans a blind field.
  gyro_track_.yaw_deg += g.valid ? e.yaw_deg : std::numeric_limits<double>::quiet_NaN();
  gyro_track_utc_s_ = k.field_utc_s;
  gyro_history_.add({k.field_utc_s, gyro_track_.roll_deg, gyro_track_.pitch_deg, gyro_track_.yaw_deg});
}

void FlightSession::forwardEnded() {
  forward_ended_ = true;
  if (!autopilot_mode_) finish();  // the autopilot's frames do not wait for the forward camera
}

void FlightSession::expire(double utc_s) {
  releaseHeld([&](const core::Frame& d) { return downReady(d, utc_s); });
}

void FlightSession::finish() {
  releaseHeld([](const core::Frame&) { return true; });
}

bool FlightSession::onGpsLink(const GpsLink& link) {
  if (link.reporting != gps_.reporting) {
    goLive();
    // A link that stopped reporting gives no speed at all: its last fixes are not current.
    if (link.reporting != pipeline_has_live_) {
      std::swap(down_.speed(), spare_speed_);
      pipeline_has_live_ = link.reporting;
    }
  }
  gps_ = link;
  if (supervisor_.mode() != control::Mode::automatic || (link.reporting && link.has_fix)) return false;
  supervisor_.requestMode(control::Mode::manual);
  return true;
}

void FlightSession::onGpsFix(const core::GpsFix& fix) {
  goLive();
  // One filter step; an epoch reported twice (gpsd's TPV from GGA, then from RMC): the later wins.
  gps::GroundSpeedEstimator& speed = liveSpeed();
  speed.add(fix);
  if (!speed.fixes().empty()) speed.forgetBefore(speed.fixes().back().utc_s - kGpsHistory_s);
}

control::ControlOutput FlightSession::tick(double utc_s) {
  utc_s = std::max(utc_s, last_tick_utc_s_);
  last_tick_utc_s_ = utc_s;
  input_.utc_s = utc_s;
  output_ = supervisor_.update(input_);
  return output_;
}

control::ModeChange FlightSession::requestMode(control::Mode mode, double utc_s, bool outputs_ok,
                                               const std::string& outputs) {
  control::ControlInput in = input_;
  in.utc_s = utc_s;
  const control::AutoPreconditions p{outputs_ok, outputs, gps_.has_fix, gps_.state, altitude_reason_};
  return supervisor_.requestMode(mode, in, p);
}

SessionState FlightSession::state() const {
  SessionState s;
  s.input = input_;
  s.output = output_;
  s.mode = supervisor_.mode();
  s.altitude_reason = altitude_reason_;
  s.gps = gps_;
  const std::vector<core::GpsFix>& fixes = liveSpeed().fixes();
  s.gps_fixes = live_gps_ ? fixes.size() : 0;
  s.gps_speed_mps = live_gps_ && !fixes.empty() ? fixes.back().speed_mps : core::kNaN;
  s.held_frames = held_.size();
  return s;
}

}  // namespace monoalt::session
