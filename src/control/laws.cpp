// The paper's Table 1 pitch law and the roll P law (SPEC section 7): pure functions, no state.
#include "monoalt/control/laws.hpp"

#include <algorithm>
#include <cmath>

namespace monoalt::control {

namespace {

// Table 1: each 2 m band of dH moves the stick by 0.416 V; 10 m saturates it.
constexpr double kStepBand_m = 2.0;
constexpr double kStepPerBand_v = 0.416;
constexpr double kSaturation_m = 10.0;

// Servo polarity: mirroring about neutral keeps 0.004 <-> 4.996 and 2.5 fixed.
double mirror(double v, bool invert) { return invert ? 2.0 * kNeutral_v - v : v; }

}  // namespace

double clampVoltage(double v) {
  // NaN compares false with everything, so std::clamp would pass it through: a D/A must never
  // see it (SPEC section 11), and neutral is the only safe guess.
  if (std::isnan(v)) return kNeutral_v;
  return std::clamp(v, kMin_v, kMax_v);
}

double pitchVoltage(double altitude_m, const PitchLawParams& params) {
  const double delta_h_m = params.target_altitude_m - altitude_m;
  // An infinite altitude is a broken estimate, not a real 1e308 m error: hold neutral rather
  // than dive or climb at full stick.
  if (!std::isfinite(altitude_m) || !std::isfinite(delta_h_m)) return kNeutral_v;

  double v = kNeutral_v;
  if (delta_h_m <= -kSaturation_m) {
    v = kMin_v;  // Table 1 row "dH <= -10": too high, full nose down
  } else if (delta_h_m >= kSaturation_m) {
    v = kMax_v;  // Table 1 row "dH >= 10": too low, full nose up
  } else if (delta_h_m != 0.0) {
    // Table 1: floor, not truncation, so the band just below 0 already steps (floor(-0.1/2) = -1)
    // while the band just above 0 stays at 2.5: the paper's table is asymmetric by design.
    v = std::floor(delta_h_m / kStepBand_m) * kStepPerBand_v + kNeutral_v;
  }
  return clampVoltage(mirror(v, params.invert));
}

double rollVoltage(double roll_deg, const RollLawParams& params) {
  if (std::isnan(roll_deg)) return kNeutral_v;
  // Positive roll = right wing down (SPEC section 2), so the command opposes it.
  const double v = kNeutral_v + params.gain_v_per_deg * (0.0 - roll_deg);
  // Clamp before mirroring so both polarities saturate at exactly the legal ends.
  return clampVoltage(mirror(clampVoltage(v), params.invert));
}

}  // namespace monoalt::control
