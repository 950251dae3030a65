// The pitch law of the paper's Table 1 and the roll P law (SPEC section 7), as pure functions.
#pragma once

namespace monoalt::control {

inline constexpr double kNeutral_v = 2.5;
inline constexpr double kMin_v = 0.004;
inline constexpr double kMax_v = 4.996;

/// Clamps any value (NaN included, which maps to neutral) into the D/A's legal range.
double clampVoltage(double v);

struct PitchLawParams {
  double target_altitude_m = 30.0;
  bool invert = false;  ///< servo polarity: mirror the voltage about 2.5 V
};

/// Table 1 with dH = target - H: 2.5 at dH = 0; floor(dH/2)*0.416 + 2.5 for -10 < dH < 10;
/// 0.004 at dH <= -10; 4.996 at dH >= 10. NaN altitude -> neutral.
double pitchVoltage(double altitude_m, const PitchLawParams& params);

struct RollLawParams {
  double gain_v_per_deg = 0.05;
  bool invert = false;
};

/// roll_v = clamp(2.5 + gain * (0 - roll_deg), 0.004, 4.996). NaN roll -> neutral.
double rollVoltage(double roll_deg, const RollLawParams& params);

}  // namespace monoalt::control
