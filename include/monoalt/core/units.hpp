// Angle units shared by every module: pi, the degree/radian factors, wrapping into [0, 360).
#pragma once

#include <cmath>
#include <numbers>

namespace monoalt::core {

inline constexpr double kPi = std::numbers::pi;
// Products, not quotients: x * kDegToRad and x / kRadToDeg can differ in the last bit, so a
// call site keeps the form it has (a change of form is a change of results).
inline constexpr double kDegToRad = kPi / 180.0;
inline constexpr double kRadToDeg = 180.0 / kPi;

/// An angle in degrees wrapped into [0, 360), SPEC's range for angles (NaN and infinities give
/// NaN). A value a hair below a multiple of 360, whose shifted value rounds to 360.0, gives 0.
inline double wrap360(double deg) {
  double r = std::fmod(deg, 360.0);
  if (r < 0.0) r += 360.0;
  return r >= 360.0 ? 0.0 : r;
}

}  // namespace monoalt::core
