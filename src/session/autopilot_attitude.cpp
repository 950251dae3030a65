// AutopilotAttitudeTrack: linear interpolation of the autopilot's attitude samples.
#include "monoalt/session/autopilot_attitude.hpp"

#include <algorithm>
#include <cmath>

namespace monoalt::session {

namespace {
/// a - b in (-180, 180].
double wrapDeg(double d) {
  d = std::remainder(d, 360.0);
  return d <= -180.0 ? d + 360.0 : d;
}
}  // namespace

void AutopilotAttitudeTrack::add(const AutopilotAttitude& a) {
  if (!samples_.empty() && !(a.utc_s > samples_.back().utc_s)) return;
  samples_.push_back(a);
  while (samples_.front().utc_s < a.utc_s - params_.keep_s) samples_.pop_front();
}

std::optional<vision::Attitude> AutopilotAttitudeTrack::at(double t_s) const {
  // The first sample at or after t, and the one before it.
  const auto after = std::lower_bound(samples_.begin(), samples_.end(), t_s,
                                      [](const AutopilotAttitude& s, double t) { return s.utc_s < t; });
  if (after == samples_.end()) return std::nullopt;
  if (after->utc_s == t_s) return vision::Attitude{after->roll_deg, after->pitch_deg, after->yaw_deg};
  if (after == samples_.begin()) return std::nullopt;
  const AutopilotAttitude& b = *std::prev(after);
  const AutopilotAttitude& e = *after;
  if (e.utc_s - b.utc_s > params_.max_gap_s) return std::nullopt;
  const double w = (t_s - b.utc_s) / (e.utc_s - b.utc_s);
  return vision::Attitude{b.roll_deg + w * (e.roll_deg - b.roll_deg), b.pitch_deg + w * (e.pitch_deg - b.pitch_deg),
                          b.yaw_deg + w * wrapDeg(e.yaw_deg - b.yaw_deg)};
}

std::optional<std::pair<vision::Attitude, vision::Attitude>> AutopilotAttitudeTrack::between(double t0_s,
                                                                                             double t1_s) const {
  const std::optional<vision::Attitude> a0 = at(t0_s), a1 = at(t1_s);
  if (!a0 || !a1) return std::nullopt;
  vision::Attitude b = *a1;
  b.yaw_deg = a0->yaw_deg + wrapDeg(a1->yaw_deg - a0->yaw_deg);
  return std::make_pair(*a0, b);
}

bool autopilotFrameReady(double t1_s, double latest_sample_utc_s, double now_utc_s) {
  // NaN (no sample yet) compares false: ready at once.
  return !(latest_sample_utc_s >= t1_s - kAutopilotStale_s) || latest_sample_utc_s >= t1_s ||
         now_utc_s >= t1_s + kMaxAutopilotHold_s;
}

}  // namespace monoalt::session
