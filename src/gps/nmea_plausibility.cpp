// Plausibility of NMEA epochs: speeds, accelerations and position jumps no small fixed-wing can fly.
#include <algorithm>
#include <cmath>
#include <optional>

#include "monoalt/gps/nmea.hpp"
#include "nmea_detail.hpp"

namespace monoalt::gps {
namespace {

/// Great-circle distance (haversine on the mean Earth radius): ample for a plausibility bound.
double distanceM(const core::GpsFix& a, const core::GpsFix& b) {
  constexpr double kEarthRadiusM = 6'371'008.8;
  constexpr double kRad = 3.14159265358979323846 / 180.0;
  const double s_lat = std::sin(0.5 * (b.lat_deg - a.lat_deg) * kRad);
  const double s_lon = std::sin(0.5 * (b.lon_deg - a.lon_deg) * kRad);
  const double h = s_lat * s_lat + std::cos(a.lat_deg * kRad) * std::cos(b.lat_deg * kRad) * s_lon * s_lon;
  return 2.0 * kEarthRadiusM * std::asin(std::min(1.0, std::sqrt(h)));
}


/// The first bound `f` breaks, against the last plausible fixes with a speed and with a position.
std::optional<Implausibility> implausibility(const core::GpsFix& f, const core::GpsFix* last_speed,
                                             const core::GpsFix* last_position, const PlausibilityParams& p) {
  const bool has_speed = std::isfinite(f.speed_mps);
  if (has_speed && f.speed_mps > p.max_speed_mps) {
    return Implausibility{Implausible::speed, detail::formatted("speed %.1f m/s above %.1f m/s", f.speed_mps, p.max_speed_mps)};
  }
  if (has_speed && last_speed != nullptr) {
    const double dt_s = f.utc_s - last_speed->utc_s;
    const double accel_mps2 = std::abs(f.speed_mps - last_speed->speed_mps) / dt_s;
    if (accel_mps2 > p.max_accel_mps2) {
      return Implausibility{Implausible::acceleration,
                            detail::formatted("speed %.2f m/s %.2f s after %.2f m/s: %.1f m/s2 above %.1f m/s2", f.speed_mps,
                                      dt_s, last_speed->speed_mps, accel_mps2, p.max_accel_mps2)};
    }
  }
  if (f.has_position && last_position != nullptr) {
    const double dt_s = f.utc_s - last_position->utc_s;
    const double jump_m = distanceM(*last_position, f);
    const double limit_m = p.max_speed_mps * dt_s + p.jump_margin_m;
    if (jump_m > limit_m) {
      return Implausibility{Implausible::position_jump,
                            detail::formatted("position moved %.1f m in %.2f s, more than %.1f m", jump_m, dt_s, limit_m)};
    }
  }
  return std::nullopt;
}

}  // namespace

std::optional<Implausibility> PlausibilityScreen::screen(const core::GpsFix& fix) {
  // A fix not after the references (a receiver or gpsd that started again): they are no bound for
  // it, it starts the comparison afresh. parseNmea never gets here: it skips such epochs first.
  if (last_speed_ && !(fix.utc_s > last_speed_->utc_s)) last_speed_.reset();
  if (last_position_ && !(fix.utc_s > last_position_->utc_s)) last_position_.reset();
  std::optional<Implausibility> bad = implausibility(fix, last_speed_ ? &*last_speed_ : nullptr,
                                                     last_position_ ? &*last_position_ : nullptr, params_);
  if (bad) {
    ++rejected_[static_cast<std::size_t>(bad->kind)];
    return bad;
  }
  if (std::isfinite(fix.speed_mps)) last_speed_ = fix;
  if (fix.has_position) last_position_ = fix;
  return std::nullopt;
}

}  // namespace monoalt::gps
