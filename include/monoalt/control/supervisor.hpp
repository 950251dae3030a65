// Mode and failsafe supervisor: MANUAL/AUTO, timeouts, neutral outputs. Pure state machine.
#pragma once

#include <string>

#include "monoalt/control/laws.hpp"
#include "monoalt/core/gps_fix.hpp"

namespace monoalt::control {

enum class Mode { manual, automatic };
const char* modeName(Mode m);  ///< "MANUAL" / "AUTO"

struct SupervisorParams {
  double altitude_timeout_s = 0.5;
  double skyline_timeout_s = 0.5;
  PitchLawParams pitch;
  RollLawParams roll;
};

/// Inputs at one control tick; times are UTC seconds.
struct ControlInput {
  double utc_s = core::kNaN;
  double altitude_m = core::kNaN;        ///< latest valid altitude for control (NaN if none yet)
  double altitude_utc_s = core::kNaN;    ///< when that altitude was valid
  double roll_deg = core::kNaN;          ///< latest valid skyline roll
  double roll_utc_s = core::kNaN;
};

struct ControlOutput {
  double utc_s = core::kNaN;
  Mode mode = Mode::manual;
  double delta_h_m = core::kNaN;  ///< target - altitude used (NaN when no altitude)
  double pitch_v = kNeutral_v;
  double roll_v = kNeutral_v;
  bool pitch_failsafe = false;    ///< altitude older than altitude_timeout_s (in AUTO)
  bool roll_failsafe = false;     ///< skyline older than skyline_timeout_s (in AUTO)
};

/// What AUTO needs besides a fresh altitude, as the edges report it (SPEC section 7).
struct AutoPreconditions {
  bool outputs_ok = true;       ///< the D/A outputs are open
  std::string outputs;          ///< the D/A's description or its open error
  bool gps_fix = true;          ///< the receiver reports a position fix
  std::string gps_state;        ///< the GPS link's state ("lost", "silent", "no fix", ...)
  std::string altitude_reason;  ///< why the last pair had no altitude ("" if it had one)
};

/// The outcome of a mode request.
struct ModeChange {
  bool accepted = false;
  std::string reason;  ///< why refused, e.g. "no valid altitude"
};

class Supervisor {
public:
  explicit Supervisor(SupervisorParams params);

  /// AUTO is refused while `can_auto` is false (the caller passes the reason). MANUAL always works.
  ModeChange requestMode(Mode m, bool can_auto = true, const std::string& why_not = {});
  /// The operator's request, judged here: AUTO needs D/A outputs, a GPS fix and an altitude no
  /// older than altitude_timeout_s at in.utc_s (autoRefusal says why not). MANUAL always works.
  ModeChange requestMode(Mode m, const ControlInput& in, const AutoPreconditions& p);
  /// Why AUTO would be refused now, or "" if it would be accepted.
  [[nodiscard]] std::string autoRefusal(const ControlInput& in, const AutoPreconditions& p) const;
  [[nodiscard]] Mode mode() const { return mode_; }

  /// One control tick. MANUAL: both neutral. AUTO: Table 1 / roll law, each output neutral
  /// while its input is missing or stale.
  [[nodiscard]] ControlOutput update(const ControlInput& in) const;

  /// Both outputs neutral: what the daemon writes on exit.
  [[nodiscard]] static ControlOutput neutral(double utc_s);

  [[nodiscard]] const SupervisorParams& params() const { return params_; }

private:
  SupervisorParams params_;
  Mode mode_ = Mode::manual;
};

}  // namespace monoalt::control
