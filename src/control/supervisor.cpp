// Mode and failsafe supervisor (SPEC section 7): MANUAL/AUTO and the per-axis input timeouts.
#include "monoalt/control/supervisor.hpp"

#include <cmath>
#include <utility>

namespace monoalt::control {

namespace {

// An input is usable when it exists and its age is within the timeout. Every comparison with a
// NaN is false, so a missing value or timestamp (or a NaN timeout) fails safe to "stale". A
// negative age (input stamped after the tick, e.g. clock jitter between threads) counts as fresh.
bool fresh(double value, double value_utc_s, double now_utc_s, double timeout_s) {
  if (!std::isfinite(value)) return false;
  const double age_s = now_utc_s - value_utc_s;
  return age_s <= timeout_s;
}

}  // namespace

const char* modeName(Mode m) {
  switch (m) {
    case Mode::manual: return "MANUAL";
    case Mode::automatic: return "AUTO";
  }
  return "MANUAL";  // unreachable for valid enumerators; MANUAL is the safe reading
}

Supervisor::Supervisor(SupervisorParams params) : params_(std::move(params)) {}

ModeChange Supervisor::requestMode(Mode m, bool can_auto, const std::string& why_not) {
  // MANUAL is the operator's way out and must never be refused.
  if (m == Mode::manual) {
    mode_ = Mode::manual;
    return {true, {}};
  }
  if (!can_auto) {
    return {false, why_not.empty() ? std::string("AUTO not available") : why_not};
  }
  mode_ = Mode::automatic;
  return {true, {}};
}

std::string Supervisor::autoRefusal(const ControlInput& in, const AutoPreconditions& p) const {
  if (!p.outputs_ok) return "no D/A outputs (" + p.outputs + ")";
  if (!p.gps_fix) return "no GPS fix (gps " + p.gps_state + ")";
  // The same freshness as the pitch law's: AUTO would at once hold pitch neutral otherwise.
  if (!fresh(in.altitude_m, in.altitude_utc_s, in.utc_s, params_.altitude_timeout_s)) {
    return "no valid altitude" + (p.altitude_reason.empty() ? std::string() : " (" + p.altitude_reason + ")");
  }
  return {};
}

ModeChange Supervisor::requestMode(Mode m, const ControlInput& in, const AutoPreconditions& p) {
  const std::string why = m == Mode::automatic ? autoRefusal(in, p) : std::string();
  return requestMode(m, why.empty(), why);
}

ControlOutput Supervisor::update(const ControlInput& in) const {
  ControlOutput out;
  out.utc_s = in.utc_s;
  out.mode = mode_;
  // dH is reported whenever an altitude exists, in either mode and even when stale, so the
  // telemetry shows what the pilot would be commanded; pitch_failsafe says whether it was used.
  if (std::isfinite(in.altitude_m)) {
    out.delta_h_m = params_.pitch.target_altitude_m - in.altitude_m;
  }
  if (mode_ == Mode::manual) return out;  // MANUAL: both neutral, no failsafe to report

  if (fresh(in.altitude_m, in.altitude_utc_s, in.utc_s, params_.altitude_timeout_s)) {
    out.pitch_v = pitchVoltage(in.altitude_m, params_.pitch);  // Table 1
  } else {
    out.pitch_failsafe = true;  // failsafe.altitude_timeout_s: pitch neutral
  }
  if (fresh(in.roll_deg, in.roll_utc_s, in.utc_s, params_.skyline_timeout_s)) {
    out.roll_v = rollVoltage(in.roll_deg, params_.roll);
  } else {
    out.roll_failsafe = true;  // failsafe.skyline_timeout_s: roll neutral
  }
  return out;
}

ControlOutput Supervisor::neutral(double utc_s) {
  ControlOutput out;
  out.utc_s = utc_s;
  out.mode = Mode::manual;
  return out;  // defaults are both outputs at kNeutral_v, no altitude, no failsafe
}

}  // namespace monoalt::control
