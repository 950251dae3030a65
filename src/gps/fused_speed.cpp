// The fused ground speed: tangent-plane velocity Kalman filters on the fixes' positions and the
// receiver's velocity, a smooth and an agile one run as interacting multiple models.
#include "fused_speed.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <utility>

#include <Eigen/Dense>
#include <GeographicLib/LocalCartesian.hpp>

#include "monoalt/core/units.hpp"

namespace monoalt::gps::detail {
namespace {

// A fused filter that has not seen a measurement for this long starts again from the next fix.
constexpr double kMaxGap_s = 2.0;
// Below this speed a speed-only measurement (no course) says nothing about direction and its
// linearisation breaks down.
constexpr double kMinSpeedForSpeedOnly_mps = 1.0;

using Vec2 = Eigen::Vector2d;
using Mat2 = Eigen::Matrix2d;

/// Running estimate of the epoch-to-epoch position sigma from the third differences of evenly
/// spaced positions, p3 - 3 p2 + 3 p1 - p0: white noise of sigma s gives a variance of 20 s^2 per
/// axis, while a motion of constant acceleration gives zero (a jerk j gives j dt^3, negligible at
/// GPS rates), and so does any slow wander of the position error.
class PositionScatter {
public:
  void clear() {
    count_ = 0;
    filled_ = 0;
    next_ = 0;
  }

  void add(double t_s, const Vec2& p) {
    if (count_ == kHistory) {
      std::rotate(t_.begin(), t_.begin() + 1, t_.end());
      std::rotate(p_.begin(), p_.begin() + 1, p_.end());
      --count_;
    }
    t_[count_] = t_s;
    p_[count_] = p;
    ++count_;
    if (count_ < kHistory) return;
    const double dt = t_[1] - t_[0];
    for (std::size_t i = 2; i < kHistory; ++i) {
      if (std::abs(t_[i] - t_[i - 1] - dt) > kEvenTolerance * dt) return;  // unevenly spaced
    }
    const Vec2 d3 = p_[3] - 3.0 * p_[2] + 3.0 * p_[1] - p_[0];
    sum_sq_[next_] = d3.squaredNorm() / (2.0 * 20.0);
    next_ = (next_ + 1) % kWindow;
    filled_ = std::min(filled_ + 1, kWindow);
  }

  /// Mean per-axis variance over the window, or NaN until enough epochs were seen.
  [[nodiscard]] double variance() const {
    if (filled_ < kMinEpochs) return core::kNaN;
    double sum = 0.0;
    for (std::size_t i = 0; i < filled_; ++i) sum += sum_sq_[i];
    return sum / static_cast<double>(filled_);
  }

private:
  static constexpr std::size_t kHistory = 4;
  static constexpr std::size_t kWindow = 50;     // epochs (5 s at 10 Hz)
  static constexpr std::size_t kMinEpochs = 10;  // 20 squares: sigma known to about 16%
  static constexpr double kEvenTolerance = 0.01;
  std::array<double, kHistory> t_{};
  std::array<Vec2, kHistory> p_{};
  std::array<double, kWindow> sum_sq_{};
  std::size_t count_ = 0;
  std::size_t filled_ = 0;
  std::size_t next_ = 0;
};

/// Kalman filter in a tangent plane, state [s, u, a, c] per axis (east, north): s the position
/// the fixes report, u and a its velocity and acceleration, c the velocity of the position error
/// (its slow wander). The true velocity is u - c: the positions give u with very little short-term
/// noise, the receiver's speed and course give u - c, so the filter learns the wander's velocity
/// c and keeps the positions' precision without their drift. White jerk and acceleration drive
/// (s, u, a); c is a first-order Gauss-Markov process.
class VelocityFilter {
public:
  /// snap_noise_mps4: this model's white-snap density (the parameters' own, or the manoeuvre model's).
  VelocityFilter(const GroundSpeedParams& p, double snap_noise_mps4)
      : q_snap_(snap_noise_mps4 * snap_noise_mps4),
        q_jerk_(p.jerk_noise_mps3 * p.jerk_noise_mps3),
        q_accel_(p.accel_noise_mps2 * p.accel_noise_mps2),
        r_pos_fixed_(std::max(p.position_sigma_m, 1e-4) * std::max(p.position_sigma_m, 1e-4)),
        r_pos_min_(std::max(p.position_sigma_min_m, 1e-4) * std::max(p.position_sigma_min_m, 1e-4)),
        adapt_(p.adapt_position_sigma),
        sigma_speed_(std::max(p.speed_sigma_mps, 1e-4)),
        sigma_course_rad_(std::max(p.course_sigma_deg, 0.0) * core::kDegToRad),
        drift_var_(std::max(p.drift_rate_sigma_mps, 0.0) * std::max(p.drift_rate_sigma_mps, 0.0)),
        drift_time_s_(std::max(p.drift_rate_time_s, 1e-3)),
        latency_s_(std::max(p.speed_latency_s, 0.0)) {}

  /// Runs the filter over the fix and returns (speed, course) after its update, NaN if none.
  Estimate step(const core::GpsFix& f) {
    log_likelihood_ = 0.0;
    measured_ = false;
    restarted_ = false;
    const bool pos = positioned(f);
    const bool vel = hasVelocity(f);
    const bool speed_only = !vel && hasSpeed(f);
    if (started_ && f.utc_s - last_s_ > kMaxGap_s) started_ = false;
    if (!started_) {
      if (!pos) return none();
      start(f);
      return output(f);
    }
    const bool speed_usable =
        speed_only && velocity_known_ && receiverSeenVelocity().norm() >= kMinSpeedForSpeedOnly_mps;
    if (!pos && !vel && !speed_usable) return none();  // nothing to learn from this fix

    predict(f.utc_s - last_s_);
    last_s_ = f.utc_s;
    const Mat2 m = rotationAt(f);
    if (pos) scatter_.add(f.utc_s, measuredPosition(f));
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
  static constexpr int kN = 10;
  using Vec8 = Eigen::Matrix<double, kN, 1>;
  using Mat8 = Eigen::Matrix<double, kN, kN>;
  using H2 = Eigen::Matrix<double, 2, kN>;
  // Offsets of the 2-vectors in the state.
  static constexpr int kS = 0;
  static constexpr int kU = 2;
  static constexpr int kA = 4;
  static constexpr int kJ = 6;
  static constexpr int kC = 8;
  static constexpr int kOrder = 4;  // s, u, a, j per axis
  // Prior sigma of the acceleration at a start: a manoeuvring aircraft, not a rocket.
  static constexpr double kStartAccelSigma_mps2 = 1.0;
  static constexpr double kStartJerkSigma_mps3 = 1.0;

  static Estimate none() { return {}; }

  [[nodiscard]] Vec2 velocity() const { return x_.segment<2>(kU) - x_.segment<2>(kC); }

  static H2 positionH() {
    H2 h = H2::Zero();
    h(0, kS) = h(1, kS + 1) = 1.0;
    return h;
  }

  [[nodiscard]] double positionVariance() const {
    if (!adapt_) return r_pos_fixed_;
    const double v = scatter_.variance();
    return std::isfinite(v) ? std::max(v, r_pos_min_) : r_pos_fixed_;
  }

  [[nodiscard]] Mat2 positionR() const { return Mat2::Identity() * positionVariance(); }

  /// The receiver measures the true velocity u - c as it was latency_s_ before the fix:
  /// u - a L + j L^2 / 2 - c (the drift's velocity does not change in that time).
  [[nodiscard]] H2 velocityH() const {
    H2 h = H2::Zero();
    h(0, kU) = h(1, kU + 1) = 1.0;
    h(0, kA) = h(1, kA + 1) = -latency_s_;
    h(0, kJ) = h(1, kJ + 1) = 0.5 * latency_s_ * latency_s_;
    h(0, kC) = h(1, kC + 1) = -1.0;
    return h;
  }

  /// The true velocity when the receiver measured it.
  [[nodiscard]] Vec2 receiverSeenVelocity() const { return velocityH() * x_; }

  void start(const core::GpsFix& f) {
    // A new tangent plane per start keeps the plane's distortion negligible on long flights.
    plane_.Reset(f.lat_deg, f.lon_deg, 0.0);
    scatter_.clear();
    scatter_.add(f.utc_s, Vec2::Zero());
    x_.setZero();
    p_.setZero();
    p_.block<2, 2>(kS, kS) = positionR();
    velocity_known_ = false;
    started_ = true;
    restarted_ = true;
    last_s_ = f.utc_s;
    if (hasVelocity(f)) setVelocity(receiverVelocity(f, Mat2::Identity()));
  }

  /// Starts u, a and c from a measured true velocity v = u - c (c at its prior, zero).
  void setVelocity(const std::pair<Vec2, Mat2>& v) {
    const Mat2 pc = Mat2::Identity() * drift_var_;
    const Mat2 pss = p_.block<2, 2>(kS, kS);
    p_.setZero();
    p_.block<2, 2>(kS, kS) = pss;
    x_.segment<2>(kU) = v.first;
    x_.segment<4>(kA).setZero();
    x_.segment<2>(kC).setZero();
    p_.block<2, 2>(kU, kU) = v.second + pc;
    p_.block<2, 2>(kU, kC) = pc;
    p_.block<2, 2>(kC, kU) = pc;
    p_.block<2, 2>(kC, kC) = pc;
    startHigherDerivatives();
    velocity_known_ = true;
  }

  /// Acceleration and jerk at their priors, zero; a jerk that no noise drives stays zero.
  void startHigherDerivatives() {
    p_.block<2, 2>(kA, kA) = Mat2::Identity() * (kStartAccelSigma_mps2 * kStartAccelSigma_mps2);
    const double jerk_var = q_snap_ > 0.0 ? kStartJerkSigma_mps3 * kStartJerkSigma_mps3 : 0.0;
    p_.block<2, 2>(kJ, kJ) = Mat2::Identity() * jerk_var;
  }

  /// Second fix without any receiver velocity: difference the two positions.
  void startVelocityFromTwoFixes(const Vec2& z) {
    // predict() left the first fix's position in place while the velocity was unknown.
    const double dt = dt_;
    const Mat2 p1 = p_.block<2, 2>(kS, kS);
    const Mat2 r = positionR();
    p_.setZero();
    x_.segment<2>(kU) = (z - x_.segment<2>(kS)) / dt;
    x_.segment<2>(kS) = z;
    x_.segment<4>(kA).setZero();
    x_.segment<2>(kC).setZero();
    p_.block<2, 2>(kS, kS) = r;
    p_.block<2, 2>(kS, kU) = r / dt;
    p_.block<2, 2>(kU, kS) = r / dt;
    p_.block<2, 2>(kU, kU) = (r + p1) / (dt * dt);
    startHigherDerivatives();
    p_.block<2, 2>(kC, kC) = Mat2::Identity() * drift_var_;
    velocity_known_ = true;
  }

  void predict(double dt) {
    dt_ = dt;
    if (!velocity_known_) return;  // nothing moves the state until a velocity is known
    const double decay = std::exp(-dt / drift_time_s_);
    // Per axis: [s u a j], with white snap, jerk and acceleration noise driving j, a and u.
    const auto fact = [](int n) { return n <= 1 ? 1.0 : n == 2 ? 2.0 : 6.0; };
    const auto power = [dt](int n) { return std::pow(dt, n); };
    Eigen::Matrix4d fk = Eigen::Matrix4d::Zero();
    for (int i = 0; i < kOrder; ++i) {
      for (int j = i; j < kOrder; ++j) fk(i, j) = power(j - i) / fact(j - i);
    }
    Eigen::Matrix4d qk = Eigen::Matrix4d::Zero();
    const std::array<double, 3> densities{q_accel_, q_jerk_, q_snap_};  // noise on u', a', j'
    for (int m = 1; m < kOrder; ++m) {
      const double qm = densities[static_cast<std::size_t>(m - 1)];
      if (qm == 0.0) continue;
      for (int i = 0; i <= m; ++i) {
        for (int j = 0; j <= m; ++j) {
          const int e = 2 * m - i - j + 1;
          qk(i, j) += qm * power(e) / (fact(m - i) * fact(m - j) * e);
        }
      }
    }
    Mat8 f = Mat8::Zero();
    Mat8 q = Mat8::Zero();
    for (int axis = 0; axis < 2; ++axis) {
      const std::array<int, kOrder> idx{kS + axis, kU + axis, kA + axis, kJ + axis};
      for (std::size_t i = 0; i < idx.size(); ++i) {
        for (std::size_t j = 0; j < idx.size(); ++j) {
          f(idx[i], idx[j]) = fk(static_cast<int>(i), static_cast<int>(j));
          q(idx[i], idx[j]) = qk(static_cast<int>(i), static_cast<int>(j));
        }
      }
      f(kC + axis, kC + axis) = decay;
      q(kC + axis, kC + axis) = drift_var_ * (1.0 - decay * decay);
    }
    x_ = f * x_;
    p_ = f * p_ * f.transpose() + q;
  }

  template <int N>
  void update(const Eigen::Matrix<double, N, kN>& h, const Eigen::Matrix<double, N, 1>& z,
              const Eigen::Matrix<double, N, N>& r) {
    const Eigen::Matrix<double, N, N> s = h * p_ * h.transpose() + r;
    const Eigen::Matrix<double, N, N> s_inv = s.inverse();
    const Eigen::Matrix<double, kN, N> k = p_ * h.transpose() * s_inv;
    const Eigen::Matrix<double, N, 1> innovation = z - h * x_;
    // Gaussian log-likelihood of the innovation, for weighing the models against each other.
    constexpr double kLog2Pi = 1.8378770664093453;
    log_likelihood_ -=
        0.5 * ((innovation.transpose() * s_inv * innovation)(0) + std::log(s.determinant()) + N * kLog2Pi);
    measured_ = true;
    x_ += k * innovation;
    // Joseph form: stays symmetric and positive definite with very unequal sigmas.
    const Mat8 i_kh = Mat8::Identity() - k * h;
    p_ = i_kh * p_ * i_kh.transpose() + k * r * k.transpose();
    p_ = 0.5 * (p_ + p_.transpose()).eval();
  }

  void updateSpeed(double speed_mps) {
    const Vec2 v = receiverSeenVelocity();
    const double norm = v.norm();
    const H2 hv = velocityH();
    const Eigen::Matrix<double, 1, kN> h = (v.x() / norm) * hv.row(0) + (v.y() / norm) * hv.row(1);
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
      plane_.Reverse(x_(kS), x_(kS + 1), 0.0, lat, lon, h, m);
    }
    Mat2 r;
    r << m[0], m[1], m[3], m[4];
    return r;
  }

  /// The receiver's speed and course as a velocity in the plane, with its covariance: tight
  /// along the track, and across it as tight as the course (never tighter than the speed).
  std::pair<Vec2, Mat2> receiverVelocity(const core::GpsFix& f, const Mat2& m) const {
    const double c = f.course_deg * core::kDegToRad;
    const Vec2 along{std::sin(c), std::cos(c)};
    const Vec2 across{std::cos(c), -std::sin(c)};
    const double sigma_across = std::hypot(f.speed_mps * sigma_course_rad_, sigma_speed_);
    const Mat2 r_local = sigma_speed_ * sigma_speed_ * along * along.transpose() +
                         sigma_across * sigma_across * across * across.transpose();
    return {m * (f.speed_mps * along), m * r_local * m.transpose()};
  }

  Estimate output(const core::GpsFix& f) const { return outputFor(x_, f); }

public:
  // For ManoeuvreFilter, which runs two of these and mixes their states (interacting multiple
  // models): both see the same fixes, so their starts, planes and position scatter agree.
  [[nodiscard]] const Vec8& state() const { return x_; }
  [[nodiscard]] const Mat8& covariance() const { return p_; }
  void setState(const Vec8& x, const Mat8& p) {
    x_ = x;
    p_ = p;
  }
  /// The filter carries a velocity into the next fix (so its state may be mixed before it).
  [[nodiscard]] bool running(double next_utc_s) const {
    return started_ && velocity_known_ && next_utc_s - last_s_ <= kMaxGap_s;
  }
  [[nodiscard]] double lastTime() const { return last_s_; }
  /// Of the last step: its measurements' log-likelihood, whether it had any, and whether it started again.
  [[nodiscard]] double logLikelihood() const { return log_likelihood_; }
  [[nodiscard]] bool measured() const { return measured_; }
  [[nodiscard]] bool restarted() const { return restarted_; }

  /// Speed, course and along-track acceleration of a state at fix f, NaN while no velocity is known.
  [[nodiscard]] Estimate outputFor(const Vec8& x, const core::GpsFix& f) const {
    if (!velocity_known_) return none();
    const Vec2 v = x.segment<2>(kU) - x.segment<2>(kC);
    const Vec2 v_local = rotationAt(f).transpose() * v;
    const double speed = v_local.norm();
    const double course =
        speed > 0.0 ? core::wrap360(std::atan2(v_local.x(), v_local.y()) * core::kRadToDeg) : core::kNaN;
    // The drift's velocity changes over minutes: the fixes' acceleration is the true one.
    const double accel = speed > 0.0 ? v.dot(x.segment<2>(kA)) / v.norm() : 0.0;
    return {speed, course, accel};
  }

private:
  double q_snap_;
  double q_jerk_;
  double q_accel_;
  double r_pos_fixed_;
  double r_pos_min_;
  bool adapt_;
  double sigma_speed_;
  double sigma_course_rad_;
  double drift_var_;
  double drift_time_s_;
  double latency_s_;
  GeographicLib::LocalCartesian plane_{GeographicLib::Geocentric::WGS84()};
  PositionScatter scatter_;
  Vec8 x_ = Vec8::Zero();
  Mat8 p_ = Mat8::Zero();
  bool started_ = false;
  bool velocity_known_ = false;
  double last_s_ = 0.0;
  double dt_ = 0.0;
  double log_likelihood_ = 0.0;
  bool measured_ = false;
  bool restarted_ = false;
};

}  // namespace

class ManoeuvreFilter::Models {
public:
  explicit Models(const GroundSpeedParams& p)
      : models_{VelocityFilter(p, p.snap_noise_mps4), VelocityFilter(p, std::max(p.manoeuvre_snap_noise_mps4, 0.0))},
        two_(p.manoeuvre_snap_noise_mps4 > 0.0),
        switch_rate_hz_(std::max(p.manoeuvre_switch_rate_hz, 0.0)) {}

  Estimate step(const core::GpsFix& f) {
    if (!two_) return models_[0].step(f);
    if (models_[0].running(f.utc_s) && models_[1].running(f.utc_s)) mix(f.utc_s - models_[0].lastTime());
    const Estimate out = models_[0].step(f);
    models_[1].step(f);
    if (models_[0].restarted()) {
      mu_ = kPrior;
    } else if (models_[0].measured() && models_[1].measured()) {
      // Weights in the log domain: one fix's likelihoods can differ by hundreds of orders.
      const double l0 = std::log(mu_[0]) + models_[0].logLikelihood();
      const double l1 = std::log(mu_[1]) + models_[1].logLikelihood();
      const double top = std::max(l0, l1);
      const double w0 = std::exp(l0 - top);
      const double w1 = std::exp(l1 - top);
      mu_ = {w0 / (w0 + w1), w1 / (w0 + w1)};
      mu_[0] = std::clamp(mu_[0], kMinWeight, 1.0 - kMinWeight);
      mu_[1] = 1.0 - mu_[0];
    }
    if (!std::isfinite(out.speed_mps)) return out;
    const Vec8 x = mu_[0] * models_[0].state() + mu_[1] * models_[1].state();
    return models_[0].outputFor(x, f);
  }

private:
  using Vec8 = Eigen::Matrix<double, 10, 1>;
  using Mat8 = Eigen::Matrix<double, 10, 10>;
  // A fresh start leans to steady flight: 0.5/0.5 cost short constant-speed flights 0.01 % of p95.
  static constexpr std::array<double, 2> kPrior{0.7, 0.3};
  static constexpr double kMinWeight = 1e-6;  // a model is never ruled out for good

  void mix(double dt_s) {
    const double p_switch = 0.5 * (1.0 - std::exp(-2.0 * switch_rate_hz_ * std::max(dt_s, 0.0)));
    // Chance of model j now, and of having been in i given j.
    const std::array<std::array<double, 2>, 2> pi{{{1.0 - p_switch, p_switch}, {p_switch, 1.0 - p_switch}}};
    std::array<Vec8, 2> x;
    std::array<Mat8, 2> p;
    for (std::size_t j = 0; j < 2; ++j) {
      const double c = pi[0][j] * mu_[0] + pi[1][j] * mu_[1];
      const double w0 = pi[0][j] * mu_[0] / c;
      const double w1 = 1.0 - w0;
      x[j] = w0 * models_[0].state() + w1 * models_[1].state();
      const Vec8 d0 = models_[0].state() - x[j];
      const Vec8 d1 = models_[1].state() - x[j];
      p[j] =
          w0 * (models_[0].covariance() + d0 * d0.transpose()) + w1 * (models_[1].covariance() + d1 * d1.transpose());
    }
    const double c0 = pi[0][0] * mu_[0] + pi[1][0] * mu_[1];
    mu_ = {c0, 1.0 - c0};
    for (std::size_t j = 0; j < 2; ++j) models_[j].setState(x[j], p[j]);
  }

  std::array<VelocityFilter, 2> models_;
  bool two_;
  double switch_rate_hz_;
  std::array<double, 2> mu_ = kPrior;
};

ManoeuvreFilter::ManoeuvreFilter(const GroundSpeedParams& p) : models_(std::make_unique<Models>(p)) {}
ManoeuvreFilter::ManoeuvreFilter(const ManoeuvreFilter& other) : models_(std::make_unique<Models>(*other.models_)) {}
ManoeuvreFilter& ManoeuvreFilter::operator=(const ManoeuvreFilter& other) {
  if (this != &other) models_ = std::make_unique<Models>(*other.models_);
  return *this;
}
ManoeuvreFilter::ManoeuvreFilter(ManoeuvreFilter&& other) noexcept = default;
ManoeuvreFilter& ManoeuvreFilter::operator=(ManoeuvreFilter&& other) noexcept = default;
ManoeuvreFilter::~ManoeuvreFilter() = default;

Estimate ManoeuvreFilter::step(const core::GpsFix& f) { return models_->step(f); }

}  // namespace monoalt::gps::detail
