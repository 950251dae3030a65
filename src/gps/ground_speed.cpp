// Ground speed per GPS fix (geodesic window, receiver, or the fused filter of fused_speed.cpp) and its
// interpolation in time.
#include "monoalt/gps/ground_speed.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <utility>
#include <vector>

#include <GeographicLib/Geodesic.hpp>

#include "monoalt/core/units.hpp"
#include "fused_speed.hpp"

namespace monoalt::gps {
namespace {

// Fused speeds further apart than this (a dropout) are interpolated with their accelerations;
// between fixes at 5 Hz or faster the straight line is more precise.
constexpr double kHermiteSpan_s = 0.25;

using detail::Estimate;
using detail::hasSpeed;
using detail::kTimeEps_s;
using detail::ManoeuvreFilter;
using detail::positioned;

/// The paper's method at fix i: geodesic distance over the sliding window that ends there, divided
/// by its duration; a window holding no other positioned fix reaches back to `previous`, the
/// positioned fix before i (none: no estimate).
void geodesicSpeed(const std::vector<core::GpsFix>& fixes, std::size_t i, double window_s,
                   const std::optional<core::GpsFix>& previous, double& speed, double& course) {
  const core::GpsFix& newest = fixes[i];
  if (!positioned(newest)) return;
  const core::GpsFix* oldest = nullptr;
  // Times increase strictly: the first fix beyond the window ends the search.
  for (std::size_t j = i; j > 0 && newest.utc_s - fixes[j - 1].utc_s <= window_s + kTimeEps_s; --j) {
    if (positioned(fixes[j - 1])) oldest = &fixes[j - 1];
  }
  if (oldest == nullptr && previous) oldest = &*previous;
  if (oldest == nullptr) return;
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  double s12_m = 0.0;
  double azi1_deg = 0.0;
  double azi2_deg = 0.0;
  geod.Inverse(oldest->lat_deg, oldest->lon_deg, newest.lat_deg, newest.lon_deg, s12_m, azi1_deg, azi2_deg);
  // The azimuth at the newest fix is the track being flown now.
  speed = s12_m / (newest.utc_s - oldest->utc_s);
  course = s12_m > 0.0 ? core::wrap360(azi2_deg) : core::kNaN;
}

std::string seconds(double s, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, s);
  return buf;
}

}  // namespace

struct GroundSpeedEstimator::Carry {
  explicit Carry(const GroundSpeedParams& p) : fused(p) {}
  ManoeuvreFilter fused;
  std::optional<core::GpsFix> last_positioned;  ///< the newest positioned fix so far (geodesic)
};

GroundSpeedEstimator::GroundSpeedEstimator(std::vector<core::GpsFix> fixes, GroundSpeedParams params)
    : fixes_(std::move(fixes)), params_(params), carry_(std::make_unique<Carry>(params_)) {
  // The readers deliver strictly increasing times; enforce it so the searches below hold.
  std::erase_if(fixes_, [](const core::GpsFix& f) { return !std::isfinite(f.utc_s); });
  std::stable_sort(fixes_.begin(), fixes_.end(),
                   [](const core::GpsFix& a, const core::GpsFix& b) { return a.utc_s < b.utc_s; });
  fixes_.erase(std::unique(fixes_.begin(), fixes_.end(),
                           [](const core::GpsFix& a, const core::GpsFix& b) { return a.utc_s == b.utc_s; }),
               fixes_.end());
  speed_mps_.reserve(fixes_.size());
  course_deg_.reserve(fixes_.size());
  accel_mps2_.reserve(fixes_.size());
  for (std::size_t i = 0; i < fixes_.size(); ++i) estimate(i);
}

GroundSpeedEstimator::GroundSpeedEstimator(const GroundSpeedEstimator& other)
    : fixes_(other.fixes_),
      params_(other.params_),
      speed_mps_(other.speed_mps_),
      course_deg_(other.course_deg_),
      accel_mps2_(other.accel_mps2_),
      estimated_(other.estimated_),
      carry_(other.carry_ ? std::make_unique<Carry>(*other.carry_) : nullptr),
      before_newest_(other.before_newest_ ? std::make_unique<Carry>(*other.before_newest_) : nullptr) {}

GroundSpeedEstimator& GroundSpeedEstimator::operator=(const GroundSpeedEstimator& other) {
  if (this != &other) *this = GroundSpeedEstimator(other);
  return *this;
}

GroundSpeedEstimator::GroundSpeedEstimator(GroundSpeedEstimator&& other) noexcept = default;
GroundSpeedEstimator& GroundSpeedEstimator::operator=(GroundSpeedEstimator&& other) noexcept = default;
GroundSpeedEstimator::~GroundSpeedEstimator() = default;

void GroundSpeedEstimator::estimate(std::size_t i) {
  const core::GpsFix& f = fixes_[i];
  double speed = core::kNaN;
  double course = core::kNaN;
  double accel = core::kNaN;
  switch (params_.source) {
    case SpeedSource::geodesic:
      geodesicSpeed(fixes_, i, params_.window_s, carry_->last_positioned, speed, course);
      break;
    case SpeedSource::receiver:
      if (hasSpeed(f)) {
        speed = f.speed_mps;
        course = std::isfinite(f.course_deg) ? core::wrap360(f.course_deg) : core::kNaN;
      }
      break;
    case SpeedSource::fused: {
      const Estimate e = carry_->fused.step(f);
      speed = e.speed_mps;
      course = e.course_deg;
      // The smooth model alone keeps the straight-line interpolation of the rule before issue 14.
      if (params_.manoeuvre_snap_noise_mps4 > 0.0) accel = e.accel_mps2;
      break;
    }
  }
  if (positioned(f)) carry_->last_positioned = f;
  speed_mps_.push_back(speed);
  course_deg_.push_back(course);
  accel_mps2_.push_back(accel);
  if (std::isfinite(speed)) estimated_.push_back(i);
}

void GroundSpeedEstimator::add(const core::GpsFix& fix) {
  if (!std::isfinite(fix.utc_s)) return;
  const bool replaces = !fixes_.empty() && fix.utc_s == fixes_.back().utc_s;
  if ((!fixes_.empty() && fix.utc_s < fixes_.back().utc_s) || (replaces && !before_newest_) || !carry_) {
    // Out of order, or a second report of an epoch the constructor was given (or a moved-from
    // estimator): no state to step from, so build again (rare: receivers report in time order).
    std::vector<core::GpsFix> all = fixes_;
    if (replaces) {
      all.back() = fix;
    } else {
      all.push_back(fix);
    }
    *this = GroundSpeedEstimator(std::move(all), params_);
    return;
  }
  if (replaces) {
    *carry_ = *before_newest_;
    fixes_.back() = fix;
    speed_mps_.pop_back();
    course_deg_.pop_back();
    accel_mps2_.pop_back();
    if (!estimated_.empty() && estimated_.back() == fixes_.size() - 1) estimated_.pop_back();
  } else {
    if (before_newest_) {
      *before_newest_ = *carry_;
    } else {
      before_newest_ = std::make_unique<Carry>(*carry_);
    }
    fixes_.push_back(fix);
  }
  estimate(fixes_.size() - 1);
}

void GroundSpeedEstimator::forgetBefore(double utc_s) {
  const auto keep = std::lower_bound(fixes_.begin(), fixes_.end(), utc_s,
                                     [](const core::GpsFix& f, double t) { return f.utc_s < t; });
  const auto n = keep - fixes_.begin();
  if (n == 0) return;
  fixes_.erase(fixes_.begin(), keep);
  speed_mps_.erase(speed_mps_.begin(), speed_mps_.begin() + n);
  course_deg_.erase(course_deg_.begin(), course_deg_.begin() + n);
  accel_mps2_.erase(accel_mps2_.begin(), accel_mps2_.begin() + n);
  const auto first = static_cast<std::size_t>(n);
  std::erase_if(estimated_, [first](std::size_t i) { return i < first; });
  for (std::size_t& i : estimated_) i -= first;
}

SpeedSample GroundSpeedEstimator::speedAt(double utc_s) const {
  SpeedSample out;
  if (!std::isfinite(utc_s)) {
    out.reason = "time is not finite";
    return out;
  }
  const auto newest_fix = std::upper_bound(fixes_.begin(), fixes_.end(), utc_s,
                                           [](double t, const core::GpsFix& f) { return t < f.utc_s; });
  if (newest_fix == fixes_.begin()) {
    out.reason = "no fix before t";
    return out;
  }
  // Age and interpolation use the fixes that have an estimate: a fix without one (no position,
  // no speed) does not make an older speed any fresher.
  const auto after = std::upper_bound(estimated_.begin(), estimated_.end(), utc_s,
                                      [this](double t, std::size_t i) { return t < fixes_[i].utc_s; });
  if (after == estimated_.begin()) {
    out.age_s = utc_s - std::prev(newest_fix)->utc_s;
    out.reason = "no speed estimate at or before t";
    return out;
  }
  const std::size_t i0 = *std::prev(after);
  out.age_s = utc_s - fixes_[i0].utc_s;
  if (out.age_s > params_.max_age_s) {
    std::string age = seconds(out.age_s, 1);
    const std::string limit = seconds(params_.max_age_s, 1);
    if (age == limit) age = seconds(out.age_s, 3);  // so that 1.04 s does not read "1.0 s > 1.0 s"
    out.reason = "stale (age " + age + " s > " + limit + " s)";
    return out;
  }
  out.speed_mps = speed_mps_[i0];
  out.course_deg = course_deg_[i0];
  if (after == estimated_.end() && std::isfinite(accel_mps2_[i0])) {
    // After the newest fix (live, every pair; in replay, past the log's end or where later fixes
    // were rejected), the fused speed goes on at its acceleration: held, a speed changing at
    // 2 m/s2 is 2 m/s (15 % at 13 m/s) off within gps.max_age_s.
    out.speed_mps = std::max(0.0, speed_mps_[i0] + accel_mps2_[i0] * out.age_s);
  }
  if (after != estimated_.end()) {
    const std::size_t i1 = *after;
    const double span_s = fixes_[i1].utc_s - fixes_[i0].utc_s;
    const double w = (utc_s - fixes_[i0].utc_s) / span_s;
    out.speed_mps = speed_mps_[i0] + w * (speed_mps_[i1] - speed_mps_[i0]);
    const double a0 = accel_mps2_[i0];
    const double a1 = accel_mps2_[i1];
    if (std::isfinite(a0) && std::isfinite(a1) && span_s > kHermiteSpan_s) {
      // Across a dropout, a cubic Hermite with the fused accelerations at both ends: a speed that
      // changes smoothly is followed where the straight line cuts the curve (its error grows as
      // the span squared, the accelerations' noise only as the span).
      const double w2 = w * w;
      const double w3 = w2 * w;
      out.speed_mps += (2.0 * w3 - 3.0 * w2 + w) * (speed_mps_[i0] - speed_mps_[i1]) +
                       span_s * ((w3 - 2.0 * w2 + w) * a0 + (w3 - w2) * a1);
    }
    const double c0 = course_deg_[i0];
    const double c1 = course_deg_[i1];
    if (std::isfinite(c0) && std::isfinite(c1)) {
      const double arc = std::remainder(c1 - c0, 360.0);  // shortest way round, in [-180, 180]
      out.course_deg = core::wrap360(c0 + w * arc);
    }
  }
  out.valid = true;
  return out;
}

}  // namespace monoalt::gps
