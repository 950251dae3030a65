// The fused ground speed's filter (speed.source: fused), internal to the gps module: what
// ground_speed.cpp needs of fused_speed.cpp, and the fix predicates both use.
#pragma once

#include <cmath>
#include <memory>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/ground_speed.hpp"

namespace monoalt::gps::detail {

// Fix times are microsecond-exact values near 1.7e9 s, where a double's step is 0.24 us.
inline constexpr double kTimeEps_s = 1e-6;

inline bool positioned(const core::GpsFix& f) {
  return f.has_position && std::isfinite(f.lat_deg) && std::isfinite(f.lon_deg);
}

inline bool hasSpeed(const core::GpsFix& f) { return std::isfinite(f.speed_mps) && f.speed_mps >= 0.0; }

inline bool hasVelocity(const core::GpsFix& f) { return hasSpeed(f) && std::isfinite(f.course_deg); }

/// One fix's fused estimate.
struct Estimate {
  double speed_mps = core::kNaN;
  double course_deg = core::kNaN;
  double accel_mps2 = core::kNaN;  ///< rate of change of the speed
};

/// Two velocity filters, a smooth one (the parameters' snap noise) for steady flight and an agile
/// one (manoeuvre_snap_noise_mps4) for speed changes and turns, run as interacting multiple
/// models (Blom and Bar-Shalom): before each fix their states are mixed by the chance of a switch,
/// after it each model's weight follows how well it predicted the fix; the output is the weighted
/// state. Steady flight keeps the smooth model's precision, a manoeuvre gets the agile model's
/// lag-free track within a few fixes. manoeuvre_snap_noise_mps4 = 0: the smooth model alone.
class ManoeuvreFilter {
public:
  explicit ManoeuvreFilter(const GroundSpeedParams& p);
  ManoeuvreFilter(const ManoeuvreFilter& other);
  ManoeuvreFilter& operator=(const ManoeuvreFilter& other);
  ManoeuvreFilter(ManoeuvreFilter&& other) noexcept;
  ManoeuvreFilter& operator=(ManoeuvreFilter&& other) noexcept;
  ~ManoeuvreFilter();

  /// Takes fix `f` in (fixes in time order); the estimate at its time (NaN speed: none yet).
  Estimate step(const core::GpsFix& f);

private:
  class Models;
  std::unique_ptr<Models> models_;
};

}  // namespace monoalt::gps::detail
