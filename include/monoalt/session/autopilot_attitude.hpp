// The autopilot's attitude (MAVLink ATTITUDE, down.attitude_compensation: mavlink) as timestamped
// samples on the session's time line, interpolated to the two field times of a downward pair.
// Pure: the edge maps time_boot_ms to the time line (mavlink::BootClock) and hands samples in.
#pragma once

#include <deque>
#include <optional>
#include <utility>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/vision/attitude.hpp"

namespace monoalt::session {

/// One ATTITUDE, in degrees, at the time the autopilot measured it (SPEC section 2's signs).
struct AutopilotAttitude {
  double utc_s = 0.0;
  double roll_deg = 0.0, pitch_deg = 0.0, yaw_deg = 0.0;
};

struct AutopilotTrackParams {
  /// Two samples further apart than this do not bracket a field time: the attitude between them
  /// is not known well enough (ATTITUDE should stream at 20 Hz or more).
  double max_gap_s = 0.1;
  double keep_s = 2.0;  ///< history kept behind the newest sample
};

/// Samples in time order; between() interpolates linearly, never extrapolates.
class AutopilotAttitudeTrack {
 public:
  explicit AutopilotAttitudeTrack(AutopilotTrackParams params = {}) : params_(params) {}
  /// A sample not after the newest is ignored (the time line only moves on).
  void add(const AutopilotAttitude& a);
  /// The attitude at the two field times, each from the two samples around it (yaw the shorter
  /// way round; a1's yaw is a0's plus the change, so that it may leave +-180); nullopt if either
  /// time is not bracketed by samples at most max_gap_s apart.
  [[nodiscard]] std::optional<std::pair<vision::Attitude, vision::Attitude>> between(double t0_s, double t1_s) const;
  [[nodiscard]] double latestUtc() const { return samples_.empty() ? core::kNaN : samples_.back().utc_s; }
  [[nodiscard]] std::size_t size() const { return samples_.size(); }

 private:
  [[nodiscard]] std::optional<vision::Attitude> at(double t_s) const;
  AutopilotTrackParams params_;
  std::deque<AutopilotAttitude> samples_;
};

/// A downward frame waits for the autopilot's attitude after its second field (`t1_s`) while the
/// stream is live: it is ready once the newest sample is at or after t1_s, at `now_utc_s`
/// kMaxAutopilotHold_s past t1_s, or at once when the newest sample is older than
/// kAutopilotStale_s before t1_s (none yet, or the link is silent: nothing to wait for).
inline constexpr double kMaxAutopilotHold_s = 0.1;
inline constexpr double kAutopilotStale_s = 0.25;
[[nodiscard]] bool autopilotFrameReady(double t1_s, double latest_sample_utc_s, double now_utc_s);

}  // namespace monoalt::session
