// One flight session: both pipelines, the attitude history, the GPS speed and the supervisor,
// fed by events in time order. Replay and the live daemon drive the same session, so live
// equals replay by construction. Pure and single-threaded: no I/O, clocks, threads or logging.
#pragma once

#include <deque>
#include <string>
#include <vector>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/control/supervisor.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/session/autopilot_attitude.hpp"
#include "monoalt/session/downward_pipeline.hpp"
#include "monoalt/session/forward_pipeline.hpp"
#include "monoalt/session/settings.hpp"
#include "monoalt/vision/attitude.hpp"

namespace monoalt::session {

/// What the driver learns as frames are measured, in the order they are measured. A listener may
/// call the session's tick(), requestMode() and the const queries, never its on*() events.
class SessionListener {
public:
  virtual ~SessionListener() = default;
  /// A downward frame was measured (after the forward frames it waited for, if any); `motion` is
  /// its pair's motion field, valid during the call.
  virtual void altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& sample,
                                const vision::MotionField& motion) = 0;
  virtual void skylineMeasured(const core::Frame& frame, const SkylineSample& sample) = 0;
};

/// The GPS link as the edge sees it (gpsd connection, receiver fix); replay's log is always "fix".
struct GpsLink {
  bool has_fix = false;
  std::string state = "connecting";  ///< "fix", "no fix", "silent", "lost", "connecting"
  /// The source is connected and reporting: false (gpsd lost, or silent for longer than
  /// gps.max_age_s) makes the speed unknown at once, so no pair is measured on the last fixes.
  bool reporting = true;
};

/// The session's view of the inputs of the control laws, for status displays.
struct SessionState {
  control::ControlInput input;    ///< the latest altitude and roll, at the last tick's time
  control::ControlOutput output;  ///< the last tick's output
  control::Mode mode = control::Mode::manual;
  std::string altitude_reason;    ///< why the last pair had no altitude ("" if it had one)
  GpsLink gps;
  std::size_t gps_fixes = 0;      ///< live fixes held for the speed model
  double gps_speed_mps = core::kNaN;  ///< the receiver's speed in the newest of them
  std::size_t held_frames = 0;    ///< downward frames waiting for the forward camera
};

/// How long a held downward frame may wait past attitudeLag() for the forward frame after it:
/// one forward frame period and a little (a forward camera that stalls must not stall the
/// altitude); expire() measures it then.
inline constexpr double kMaxAttitudeHold_s = 0.035;

/// GPS fixes the live speed model holds. It is extended fix by fix, and what older fixes taught it
/// stays in its state, so its speeds are replay's (the whole log's) on a flight of any length;
/// this bounds its memory and how far back speedAt answers.
inline constexpr double kGpsHistory_s = 120.0;

/// The held-frame rule, for a session that holds downward frames (attitude compensation with a
/// forward camera): a downward frame at `down_utc_s` is final once the forward stream has
/// delivered a frame later than down_utc_s + lag_s (every skyline fix it may use is then in),
/// or at `now_utc_s` kMaxAttitudeHold_s beyond that.
[[nodiscard]] bool downFrameReady(double down_utc_s, double lag_s, double latest_forward_utc_s, double now_utc_s);

/// The level-flight position of the skyline's pitch: the mean of the fixes so far, an
/// exponential average over `time_s` once they span it.
class LevelReference {
public:
  explicit LevelReference(double time_s) : time_s_(time_s) {}
  /// The level after a fix at `pitch_deg` (0 when learning is off).
  double level(double utc_s, double pitch_deg);

private:
  double time_s_;
  double level_deg_ = core::kNaN;
  double utc_s_ = core::kNaN;  ///< of the latest fix
  std::size_t count_ = 0;
};

class FlightSession {
public:
  /// `has_forward`: a forward camera is part of the session (its frames may be late or missing).
  /// `speed`: the GPS speed model to start with (replay: the whole recorded log; live: empty,
  /// replaced by setSpeed as fixes come). `executor` splits the downward matcher (threads live
  /// outside the session; see runtime::makePartsExecutor).
  FlightSession(const SessionSettings& settings, bool has_forward, gps::GroundSpeedEstimator speed,
                altitude::CalibrationTable calibration, vision::PartsExecutor executor = {});

  void setListener(SessionListener* listener) { listener_ = listener; }

  /// A downward frame: measured now, or held until the forward frames it needs are in.
  void onDownFrame(const core::Frame& frame);
  /// A forward frame: its skyline, then the held downward frames it makes final.
  void onForwardFrame(const core::Frame& frame);
  /// One ATTITUDE of the autopilot, on the session's time line (down.attitude_compensation:
  /// mavlink), then the held downward frames it makes final. Samples come in time order.
  void onAutopilotAttitude(const AutopilotAttitude& a);
  /// The forward stream ended (end of a recording): held frames are measured, none is held again.
  void forwardEnded();
  /// A GPS fix as received (live): one step of the live speed model (the constructor's model is
  /// dropped at the first), which forgets the fixes older than kGpsHistory_s. Replay gives the
  /// whole recorded log to the constructor instead and never calls this.
  void onGpsFix(const core::GpsFix& fix);
  /// The GPS link's state. AUTO needs a GPS fix to be engaged; a link that loses it (gpsd lost
  /// or silent, a receiver without a position) ends AUTO, so that when the GPS comes back the
  /// operator engages AUTO again: it never resumes behind their back. True if it ended AUTO.
  bool onGpsLink(const GpsLink& link);

  /// Measures the held frames whose wait is over at `utc_s` (the live clock moves on even when
  /// the forward camera does not).
  void expire(double utc_s);
  /// One control tick at `utc_s` (a tick before the last one counts at the last one's time).
  control::ControlOutput tick(double utc_s);
  /// Measures every held frame (end of the session).
  void finish();

  /// The operator's MANUAL/AUTO request at `utc_s`; AUTO is judged by the supervisor on the
  /// latest altitude, the GPS link and the D/A state the edge gives.
  control::ModeChange requestMode(control::Mode mode, double utc_s, bool outputs_ok, const std::string& outputs);
  /// Replay: the control laws run as in AUTO from the start, whatever the preconditions.
  void assumeAuto() { supervisor_.requestMode(control::Mode::automatic); }

  [[nodiscard]] SessionState state() const;
  [[nodiscard]] control::Mode mode() const { return supervisor_.mode(); }
  [[nodiscard]] bool hasForward() const { return has_forward_; }
  /// Whether downward frames wait for the forward camera, and for how long after their time.
  [[nodiscard]] bool holdsDownFrames() const { return holds_; }
  [[nodiscard]] double attitudeLag() const { return lag_s_; }
  [[nodiscard]] const DownwardPipeline& downward() const { return down_; }
  [[nodiscard]] const vision::AttitudeHistory& attitudeHistory() const { return attitude_; }
  [[nodiscard]] const AutopilotAttitudeTrack& autopilotAttitude() const { return autopilot_; }

private:
  void measureDown(const core::Frame& frame);
  /// Whether held frame `d` is final at `now_utc_s` (NaN: no clock) for the attitude it waits for.
  [[nodiscard]] bool downReady(const core::Frame& d, double now_utc_s) const;
  /// From the first fix or link change on, the speed model is the live one, built from onGpsFix.
  void goLive();
  /// The live speed model, wherever it is held.
  [[nodiscard]] gps::GroundSpeedEstimator& liveSpeed();
  [[nodiscard]] const gps::GroundSpeedEstimator& liveSpeed() const;
  void addGyro(const SkylineSample& k);
  /// Measures held frames in order while `ready` says so for the oldest.
  template <typename Ready>
  void releaseHeld(Ready ready);

  SessionSettings settings_;
  bool has_forward_;
  bool forward_ended_ = false;
  bool holds_ = false;
  bool autopilot_mode_ = false;  ///< down.attitude_compensation: mavlink
  double lag_s_ = 0.0;
  bool vertical_height_;
  DownwardPipeline down_;
  ForwardPipeline forward_;
  vision::AttitudeHistory attitude_;
  AutopilotAttitudeTrack autopilot_;
  /// The visual gyro's rotations summed since its last gap, as roll and pitch fixes.
  vision::AttitudeHistory gyro_history_;
  vision::Attitude gyro_track_;
  double gyro_track_utc_s_ = core::kNaN;
  LevelReference level_;
  control::Supervisor supervisor_;
  control::ControlInput input_;
  control::ControlOutput output_;
  std::string altitude_reason_;
  GpsLink gps_;
  bool live_gps_ = false;  ///< onGpsFix or onGpsLink was called: goLive()
  /// While the link reports, the pipeline holds the live speed model and this an empty one; while
  /// it does not, the pipeline holds the empty one (no speed at all: the last fixes are not
  /// current) and this the live one, which goes on learning from the fixes.
  gps::GroundSpeedEstimator spare_speed_;
  bool pipeline_has_live_ = true;
  double last_tick_utc_s_;
  double latest_forward_utc_s_;
  std::deque<core::Frame> held_;
  SessionListener* listener_ = nullptr;
};

}  // namespace monoalt::session
