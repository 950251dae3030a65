// Ground speed per GPS fix (geodesic window, receiver, or Kalman filter) and its interpolation in time.
#include "monoalt/gps/ground_speed.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <tuple>
#include <utility>
#include <vector>

#include <Eigen/Dense>
#include <GeographicLib/Geodesic.hpp>
#include <GeographicLib/LocalCartesian.hpp>

namespace monoalt::gps {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;
// Fix times are microsecond-exact values near 1.7e9 s, where a double's step is 0.24 us.
constexpr double kTimeEps_s = 1e-6;
// A fused filter that has not seen a measurement for this long starts again from the next fix.
constexpr double kMaxGap_s = 2.0;
// Below this speed a speed-only measurement (no course) says nothing about direction and its
// linearisation breaks down.
constexpr double kMinSpeedForSpeedOnly_mps = 1.0;

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;
using Vec4 = Eigen::Matrix<double, 4, 1>;
using Mat4 = Eigen::Matrix<double, 4, 4>;

double wrap360(double deg) {
  double r = std::fmod(deg, 360.0);
  if (r < 0.0) r += 360.0;
  return r >= 360.0 ? 0.0 : r;
}

bool positioned(const core::GpsFix& f) {
  return f.has_position && std::isfinite(f.lat_deg) && std::isfinite(f.lon_deg);
}

bool hasSpeed(const core::GpsFix& f) { return std::isfinite(f.speed_mps) && f.speed_mps >= 0.0; }

bool hasVelocity(const core::GpsFix& f) { return hasSpeed(f) && std::isfinite(f.course_deg); }

/// The paper's method: geodesic distance over the sliding window, divided by its duration.
void geodesicSpeeds(const std::vector<core::GpsFix>& fixes, double window_s, std::vector<double>& speed,
                    std::vector<double>& course) {
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  std::vector<std::size_t> with_position;
  for (std::size_t i = 0; i < fixes.size(); ++i) {
    if (positioned(fixes[i])) with_position.push_back(i);
  }
  for (std::size_t p = 1; p < with_position.size(); ++p) {
    const core::GpsFix& newest = fixes[with_position[p]];
    std::size_t q = p;
    while (q > 0 && newest.utc_s - fixes[with_position[q - 1]].utc_s <= window_s + kTimeEps_s) --q;
    if (q == p) q = p - 1;  // a window holding one fix: use the previous one
    const core::GpsFix& oldest = fixes[with_position[q]];
    double s12_m = 0.0;
    double azi1_deg = 0.0;
    double azi2_deg = 0.0;
    geod.Inverse(oldest.lat_deg, oldest.lon_deg, newest.lat_deg, newest.lon_deg, s12_m, azi1_deg, azi2_deg);
    // The azimuth at the newest fix is the track being flown now.
    speed[with_position[p]] = s12_m / (newest.utc_s - oldest.utc_s);
    course[with_position[p]] = s12_m > 0.0 ? wrap360(azi2_deg) : core::kNaN;
  }
}

/// Constant-velocity Kalman filter, state [east, north, v_east, v_north] in a tangent plane.
class VelocityFilter {
public:
  explicit VelocityFilter(const GroundSpeedParams& p)
      : q_(p.accel_noise_mps2 * p.accel_noise_mps2),
        r_pos_(std::max(p.position_sigma_m, 1e-3) * std::max(p.position_sigma_m, 1e-3)),
        sigma_speed_(std::max(p.speed_sigma_mps, 1e-4)),
        sigma_course_rad_(std::max(p.course_sigma_deg, 0.0) * kDegToRad) {}

  /// Runs the filter over the fix and returns (speed, course) after its update, NaN if none.
  std::pair<double, double> step(const core::GpsFix& f) {
    const bool pos = positioned(f);
    const bool vel = hasVelocity(f);
    const bool speed_only = !vel && hasSpeed(f);
    if (started_ && f.utc_s - last_s_ > kMaxGap_s) started_ = false;
    if (!started_) {
      if (!pos) return none();
      start(f);
      return output(f);
    }
    const bool speed_usable = speed_only && velocity_known_ && x_.tail<2>().norm() >= kMinSpeedForSpeedOnly_mps;
    if (!pos && !vel && !speed_usable) return none();  // nothing to learn from this fix

    predict(f.utc_s - last_s_);
    last_s_ = f.utc_s;
    const Mat2 m = rotationAt(f);
    if (vel && !velocity_known_ && pos) {
      start(f);  // the first fix gave a position only: begin again here, with a velocity
    } else if (vel && !velocity_known_) {
      setVelocity(receiverVelocity(f, m));
    } else if (pos && !velocity_known_) {
      startVelocityFromTwoFixes(measuredPosition(f));
    } else {
      if (pos) update<2>(positionH(), measuredPosition(f), positionR());
      if (vel) {
        const auto [z, r] = receiverVelocity(f, m);
        update<2>(velocityH(), z, r);
      }
    }
    if (speed_usable) updateSpeed(f.speed_mps);
    return output(f);
  }

private:
  using H2 = Eigen::Matrix<double, 2, 4>;

  static std::pair<double, double> none() { return {core::kNaN, core::kNaN}; }

  static H2 positionH() {
    H2 h = H2::Zero();
    h(0, 0) = h(1, 1) = 1.0;
    return h;
  }

  Mat2 positionR() const { return Mat2::Identity() * r_pos_; }

  static H2 velocityH() {
    H2 h = H2::Zero();
    h(0, 2) = h(1, 3) = 1.0;
    return h;
  }

  void start(const core::GpsFix& f) {
    // A new tangent plane per start keeps the plane's distortion negligible on long flights.
    plane_.Reset(f.lat_deg, f.lon_deg, 0.0);
    x_.setZero();
    p_.setZero();
    p_(0, 0) = p_(1, 1) = r_pos_;
    velocity_known_ = false;
    started_ = true;
    last_s_ = f.utc_s;
    if (hasVelocity(f)) setVelocity(receiverVelocity(f, Mat2::Identity()));
  }

  void setVelocity(const std::pair<Vec2, Mat2>& v) {
    x_.tail<2>() = v.first;
    p_.block<2, 2>(2, 2) = v.second;
    p_.block<2, 2>(0, 2).setZero();
    p_.block<2, 2>(2, 0).setZero();
    velocity_known_ = true;
  }

  /// Second fix without any receiver velocity: difference the two positions.
  void startVelocityFromTwoFixes(const Vec2& z) {
    // predict() left the first fix's position in place while the velocity was unknown.
    const double dt = dt_;
    const Mat2 p1 = p_.block<2, 2>(0, 0);
    const Mat2 r = positionR();
    x_.tail<2>() = (z - x_.head<2>()) / dt;
    x_.head<2>() = z;
    p_.block<2, 2>(0, 0) = r;
    p_.block<2, 2>(0, 2) = r / dt;
    p_.block<2, 2>(2, 0) = r / dt;
    p_.block<2, 2>(2, 2) = (r + p1) / (dt * dt);
    velocity_known_ = true;
  }

  void predict(double dt) {
    dt_ = dt;
    if (!velocity_known_) return;  // nothing moves the state until a velocity is known
    Mat4 f = Mat4::Identity();
    f(0, 2) = f(1, 3) = dt;
    // Discretised white acceleration of spectral density q.
    Mat4 q = Mat4::Zero();
    const double d3 = q_ * dt * dt * dt / 3.0;
    const double d2 = q_ * dt * dt / 2.0;
    const double d1 = q_ * dt;
    q(0, 0) = q(1, 1) = d3;
    q(0, 2) = q(2, 0) = q(1, 3) = q(3, 1) = d2;
    q(2, 2) = q(3, 3) = d1;
    x_ = f * x_;
    p_ = f * p_ * f.transpose() + q;
  }

  template <int N>
  void update(const Eigen::Matrix<double, N, 4>& h, const Eigen::Matrix<double, N, 1>& z,
              const Eigen::Matrix<double, N, N>& r) {
    const Eigen::Matrix<double, N, N> s = h * p_ * h.transpose() + r;
    const Eigen::Matrix<double, 4, N> k = p_ * h.transpose() * s.inverse();
    x_ += k * (z - h * x_);
    // Joseph form: stays symmetric and positive definite with very unequal sigmas.
    const Mat4 i_kh = Mat4::Identity() - k * h;
    p_ = i_kh * p_ * i_kh.transpose() + k * r * k.transpose();
    p_ = 0.5 * (p_ + p_.transpose()).eval();
  }

  void updateSpeed(double speed_mps) {
    const Vec2 v = x_.tail<2>();
    const double norm = v.norm();
    Eigen::Matrix<double, 1, 4> h = Eigen::Matrix<double, 1, 4>::Zero();
    h(0, 2) = v.x() / norm;
    h(0, 3) = v.y() / norm;
    // Linearised about the current velocity, so the innovation uses the true |v|.
    const Eigen::Matrix<double, 1, 1> z{speed_mps - norm + (h * x_)(0)};
    const Eigen::Matrix<double, 1, 1> r{sigma_speed_ * sigma_speed_};
    update<1>(h, z, r);
  }

  Vec2 measuredPosition(const core::GpsFix& f) const {
    double e = 0.0;
    double n = 0.0;
    double u = 0.0;
    plane_.Forward(f.lat_deg, f.lon_deg, 0.0, e, n, u);
    return {e, n};
  }

  /// Rotation from east/north at the fix to the plane's east/north (meridians converge).
  Mat2 rotationAt(const core::GpsFix& f) const {
    std::vector<double> m(9);
    double e = 0.0;
    double n = 0.0;
    double u = 0.0;
    if (positioned(f)) {
      plane_.Forward(f.lat_deg, f.lon_deg, 0.0, e, n, u, m);
    } else {
      double lat = 0.0;
      double lon = 0.0;
      double h = 0.0;
      plane_.Reverse(x_(0), x_(1), 0.0, lat, lon, h, m);
    }
    Mat2 r;
    r << m[0], m[1], m[3], m[4];
    return r;
  }

  /// The receiver's speed and course as a velocity in the plane, with its covariance: tight
  /// along the track, and across it as tight as the course (never tighter than the speed).
  std::pair<Vec2, Mat2> receiverVelocity(const core::GpsFix& f, const Mat2& m) const {
    const double c = f.course_deg * kDegToRad;
    const Vec2 along{std::sin(c), std::cos(c)};
    const Vec2 across{std::cos(c), -std::sin(c)};
    const double sigma_across = std::hypot(f.speed_mps * sigma_course_rad_, sigma_speed_);
    const Mat2 r_local = sigma_speed_ * sigma_speed_ * along * along.transpose() +
                         sigma_across * sigma_across * across * across.transpose();
    return {m * (f.speed_mps * along), m * r_local * m.transpose()};
  }

  std::pair<double, double> output(const core::GpsFix& f) const {
    if (!velocity_known_) return none();
    const Vec2 v_local = rotationAt(f).transpose() * x_.tail<2>().eval();
    const double speed = v_local.norm();
    const double course = speed > 0.0 ? wrap360(std::atan2(v_local.x(), v_local.y()) * kRadToDeg) : core::kNaN;
    return {speed, course};
  }

  double q_;
  double r_pos_;
  double sigma_speed_;
  double sigma_course_rad_;
  GeographicLib::LocalCartesian plane_{GeographicLib::Geocentric::WGS84()};
  Vec4 x_ = Vec4::Zero();
  Mat4 p_ = Mat4::Zero();
  bool started_ = false;
  bool velocity_known_ = false;
  double last_s_ = 0.0;
  double dt_ = 0.0;
};

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", s);
  return buf;
}

}  // namespace

GroundSpeedEstimator::GroundSpeedEstimator(std::vector<core::GpsFix> fixes, GroundSpeedParams params)
    : fixes_(std::move(fixes)), params_(params) {
  // The readers deliver strictly increasing times; enforce it so the searches below hold.
  std::erase_if(fixes_, [](const core::GpsFix& f) { return !std::isfinite(f.utc_s); });
  std::stable_sort(fixes_.begin(), fixes_.end(),
                   [](const core::GpsFix& a, const core::GpsFix& b) { return a.utc_s < b.utc_s; });
  fixes_.erase(std::unique(fixes_.begin(), fixes_.end(),
                           [](const core::GpsFix& a, const core::GpsFix& b) { return a.utc_s == b.utc_s; }),
               fixes_.end());

  speed_mps_.assign(fixes_.size(), core::kNaN);
  course_deg_.assign(fixes_.size(), core::kNaN);
  switch (params_.source) {
    case SpeedSource::geodesic:
      geodesicSpeeds(fixes_, params_.window_s, speed_mps_, course_deg_);
      break;
    case SpeedSource::receiver:
      for (std::size_t i = 0; i < fixes_.size(); ++i) {
        if (!hasSpeed(fixes_[i])) continue;
        speed_mps_[i] = fixes_[i].speed_mps;
        course_deg_[i] = std::isfinite(fixes_[i].course_deg) ? wrap360(fixes_[i].course_deg) : core::kNaN;
      }
      break;
    case SpeedSource::fused: {
      VelocityFilter filter(params_);
      for (std::size_t i = 0; i < fixes_.size(); ++i) std::tie(speed_mps_[i], course_deg_[i]) = filter.step(fixes_[i]);
      break;
    }
  }
  for (std::size_t i = 0; i < fixes_.size(); ++i) {
    if (std::isfinite(speed_mps_[i])) estimated_.push_back(i);
  }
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
    std::string age = seconds(out.age_s);
    const std::string limit = seconds(params_.max_age_s);
    if (age == limit) age = std::to_string(out.age_s);  // keep "1.04 > 1.0" from reading "1.0 > 1.0"
    out.reason = "stale (age " + age + " s > " + limit + " s)";
    return out;
  }
  out.speed_mps = speed_mps_[i0];
  out.course_deg = course_deg_[i0];
  if (after != estimated_.end()) {
    const std::size_t i1 = *after;
    const double w = (utc_s - fixes_[i0].utc_s) / (fixes_[i1].utc_s - fixes_[i0].utc_s);
    out.speed_mps = speed_mps_[i0] + w * (speed_mps_[i1] - speed_mps_[i0]);
    const double c0 = course_deg_[i0];
    const double c1 = course_deg_[i1];
    if (std::isfinite(c0) && std::isfinite(c1)) {
      const double arc = std::remainder(c1 - c0, 360.0);  // shortest way round, in [-180, 180]
      out.course_deg = wrap360(c0 + w * arc);
    }
  }
  out.valid = true;
  return out;
}

}  // namespace monoalt::gps
