// Attitude compensation: rotation homographies, skyline attitude smoothing, yaw from the vectors.
#include "monoalt/vision/attitude.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "monoalt/core/units.hpp"

namespace monoalt::vision {

namespace {

/// Body (x nose, y right wing, z belly) to level world (north, east, down): yaw, pitch, roll.
cv::Matx33d bodyToWorld(const Attitude& a) {
  const double r = a.roll_deg * core::kDegToRad, p = a.pitch_deg * core::kDegToRad, y = a.yaw_deg * core::kDegToRad;
  const cv::Matx33d rx(1, 0, 0, 0, std::cos(r), -std::sin(r), 0, std::sin(r), std::cos(r));
  const cv::Matx33d ry(std::cos(p), 0, std::sin(p), 0, 1, 0, -std::sin(p), 0, std::cos(p));
  const cv::Matx33d rz(std::cos(y), -std::sin(y), 0, std::sin(y), std::cos(y), 0, 0, 0, 1);
  return rz * ry * rx;
}

// Camera (x image right, y image down, z optical axis) to body: image right is the right wing,
// image down is towards the tail, the optical axis is the belly.
const cv::Matx33d kCameraToBody(0, -1, 0, 1, 0, 0, 0, 0, 1);

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// A local fit v(t) = c0 + c1 dt + c2 dt^2 at the fixes' times `dt_s`, or without c2 for `linear`
/// (between() gives it at least three fixes, two for a line): its normal matrix, one for every
/// quantity fitted at those times.
struct LocalFit {
  LocalFit(const std::vector<double>& dt_s, bool linear) : times(dt_s), k(linear ? 2 : 3) {
    for (const double d : times) {
      const double basis[3] = {1.0, d, d * d};
      for (int r = 0; r < k; ++r) {
        for (int c = 0; c < k; ++c) normal(r, c) += basis[r] * basis[c];
      }
    }
    if (linear) normal(2, 2) = 1.0;  // c2 = 0
  }

  /// Least-squares coefficients of `v`; the mean if the fixes are degenerate.
  [[nodiscard]] cv::Vec3d fit(const std::vector<double>& v) const {
    cv::Vec3d b(0, 0, 0);
    for (std::size_t i = 0; i < times.size(); ++i) {
      const double basis[3] = {1.0, times[i], times[i] * times[i]};
      for (int r = 0; r < k; ++r) b[r] += basis[r] * v[i];
    }
    cv::Vec3d c;
    if (!cv::solve(normal, b, c, cv::DECOMP_CHOLESKY)) return {b[0] / normal(0, 0), 0.0, 0.0};
    return c;
  }

  /// The 1-sigma error of the fitted change v(dt1) - v(dt0) of `v` fitted as `c`, from the fit's
  /// residuals (their variance over the degrees of freedom, through the normal matrix); NaN
  /// without a residual degree of freedom (as many fixes as parameters: the fit passes through).
  [[nodiscard]] double changeError(const std::vector<double>& v, const cv::Vec3d& c, double dt0, double dt1) const {
    const int n = static_cast<int>(times.size());
    if (n <= k) return std::numeric_limits<double>::quiet_NaN();
    double rss = 0.0;
    for (int i = 0; i < n; ++i) {
      const double e = v[i] - evaluate(c, times[i]);
      rss += e * e;
    }
    const cv::Vec3d g(0.0, dt1 - dt0, k == 2 ? 0.0 : dt1 * dt1 - dt0 * dt0);
    cv::Vec3d x;
    if (!cv::solve(normal, g, x, cv::DECOMP_CHOLESKY)) return std::numeric_limits<double>::quiet_NaN();
    return std::sqrt(std::max(0.0, rss / (n - k) * g.dot(x)));
  }

  static double evaluate(const cv::Vec3d& c, double d) { return c[0] + d * (c[1] + d * c[2]); }

  const std::vector<double>& times;  ///< the fixes' times from the pair's middle, s
  int k;
  cv::Matx33d normal = cv::Matx33d::zeros();
};

}  // namespace

cv::Matx33d downwardCameraToWorld(const Attitude& a) { return bodyToWorld(a) * kCameraToBody; }

cv::Point2d rotatePixel(const Attitude& from, const Attitude& to, cv::Point2d p, const DownwardCamera& camera) {
  const double f = camera.focal_length_px;
  const cv::Vec3d ray((p.x - camera.principal_point_px.x) / f, (p.y - camera.principal_point_px.y) / f, 1.0);
  const cv::Vec3d seen = downwardCameraToWorld(to).t() * (downwardCameraToWorld(from) * ray);
  return {camera.principal_point_px.x + f * seen[0] / seen[2], camera.principal_point_px.y + f * seen[1] / seen[2]};
}

void AttitudeHistory::add(const AttitudeFix& fix) {
  if (!fixes_.empty() && !(fix.utc_s > fixes_.back().utc_s)) return;  // time must move on
  fixes_.push_back(fix);
  // A vector, not a deque: a copy of the history (the daemon snapshots it for every downward
  // frame) then reuses the copy's storage instead of allocating blocks.
  const auto old = std::find_if(fixes_.begin(), fixes_.end(),
                                [&](const AttitudeFix& f) { return f.utc_s >= fix.utc_s - params_.keep_s; });
  fixes_.erase(fixes_.begin(), old);
}

bool AttitudeHistory::settled(double utc_s) const {
  return !fixes_.empty() && fixes_.back().utc_s > utc_s + params_.half_window_s;
}

int AttitudeHistory::fixesNear(double utc_s, double within_s) const {
  return static_cast<int>(std::count_if(fixes_.begin(), fixes_.end(),
                                        [&](const AttitudeFix& f) { return std::abs(f.utc_s - utc_s) <= within_s; }));
}

std::optional<std::pair<Attitude, Attitude>> AttitudeHistory::between(double t0_s, double t1_s,
                                                                      RotationError* error) const {
  const double tm = 0.5 * (t0_s + t1_s), reach = params_.half_window_s + 0.5 * std::abs(t1_s - t0_s);
  std::vector<double> dt, roll, pitch, yaw;
  bool before = false, after = false, has_yaw = true;
  int left = 0, right = 0;
  for (const AttitudeFix& f : fixes_) {
    const double d = f.utc_s - tm;
    if (std::abs(d) > reach) continue;
    before = before || (f.utc_s <= t0_s && t0_s - f.utc_s <= params_.max_gap_s);
    after = after || (f.utc_s >= t1_s && f.utc_s - t1_s <= params_.max_gap_s);
    (d < 0.0 ? left : right) += 1;
    dt.push_back(d);
    roll.push_back(f.roll_deg);
    pitch.push_back(f.pitch_deg);
    yaw.push_back(f.yaw_deg);
    has_yaw = has_yaw && std::isfinite(f.yaw_deg);
  }
  // The forward frame that covers the pair lost its skyline: the pair is measured now (the
  // session does not wait longer), along the line of the fixes before, at most max_lead_s ahead
  // of the last (fixes are in time order).
  const bool lead = !after && left >= 2 && t1_s - (tm + dt.back()) <= params_.max_lead_s;
  if (!before || (!after && !lead)) return std::nullopt;
  // Where the skyline dropped a frame or two around the pair, fewer fixes are left: the fit
  // through those on both sides (at most max_gap_s from the fields) still measures the rotation,
  // where nothing would leave the pair as level as without compensation. A quadratic through
  // three (a line curves off a gust's roll by a sixth of its rotation), a line through two.
  const bool linear = lead || left + right < 3;
  const LocalFit fit(dt, linear);
  const cv::Vec3d r = fit.fit(roll), p = fit.fit(pitch);
  const double d0 = t0_s - tm, d1 = t1_s - tm;
  Attitude a0, a1;
  a0.roll_deg = LocalFit::evaluate(r, d0);
  a0.pitch_deg = LocalFit::evaluate(p, d0);
  a1.roll_deg = LocalFit::evaluate(r, d1);
  a1.pitch_deg = LocalFit::evaluate(p, d1);
  a0.yaw_deg = a1.yaw_deg = std::numeric_limits<double>::quiet_NaN();
  if (error) {
    error->roll_deg = fit.changeError(roll, r, d0, d1);
    error->pitch_deg = fit.changeError(pitch, p, d0, d1);
  }
  if (has_yaw) {
    const cv::Vec3d y = fit.fit(yaw);
    a0.yaw_deg = LocalFit::evaluate(y, d0);
    a1.yaw_deg = LocalFit::evaluate(y, d1);
  }
  return std::make_pair(a0, a1);
}

CompensationResult compensateRotation(MotionField& field, const Attitude* previous, const Attitude* current,
                                      const DownwardCamera& camera, const DirectionParams& direction,
                                      const CompensationParams& params, const YawPrior* yaw_prior) {
  CompensationResult result;
  result.roll_pitch = previous != nullptr && current != nullptr;
  if (!result.roll_pitch && !params.estimate_yaw) return result;
  Attitude a0 = result.roll_pitch ? *previous : Attitude{};
  Attitude a1 = result.roll_pitch ? *current : Attitude{};
  const double given_yaw_deg = result.roll_pitch && params.yaw_from_attitude ? a1.yaw_deg - a0.yaw_deg : 0.0;
  a0.yaw_deg = 0.0;
  a1.yaw_deg = 0.0;
  result.roll_change_deg = a1.roll_deg - a0.roll_deg;
  result.pitch_change_deg = a1.pitch_deg - a0.pitch_deg;

  // The trusted vectors, in block order as the motion analyser lists them.
  std::vector<std::size_t> index;
  std::vector<cv::Point2d> p, q;
  for (std::size_t i = 0; i < field.blocks.size(); ++i) {
    const BlockMotion& b = field.blocks[i];
    if (b.status != BlockStatus::trusted) continue;
    index.push_back(i);
    p.push_back(b.centre_px);
    q.push_back(b.centre_px + cv::Point2d(b.u_px, b.v_px));  // where it was in the previous frame
  }
  const std::size_t n = index.size();
  result.vectors = static_cast<int>(n);
  if (n == 0) return result;

  // A vector without the rotation: where the previous camera's view would have shown the match
  // had it already had the current attitude.
  std::vector<MotionVector> vectors(n);
  auto compensate = [&](double yaw_deg) {
    a1.yaw_deg = yaw_deg;
    for (std::size_t k = 0; k < n; ++k) {
      const cv::Point2d w = rotatePixel(a0, a1, q[k], camera) - p[k];
      vectors[k] = {w.x, w.y, p[k]};
    }
  };
  compensate(given_yaw_deg);
  result.yaw_change_deg = given_yaw_deg;

  const bool estimate = params.estimate_yaw && !(result.roll_pitch && params.yaw_from_attitude);
  const bool prior = estimate && yaw_prior != nullptr && std::isfinite(yaw_prior->change_deg) &&
                     yaw_prior->sigma_deg > 0.0 && std::abs(yaw_prior->change_deg) <= params.max_yaw_deg;
  if (estimate && n >= 6) {
    // Translation moves every block along the track, however far its ground; yaw moves blocks
    // ahead and behind the centre across it, in opposite senses. The across-track components
    // therefore measure yaw: r_k + yaw * j_k = 0, solved robustly.
    const std::vector<MotionVector> base = vectors;
    constexpr double kProbe_deg = 0.01;
    compensate(kProbe_deg);
    std::vector<cv::Point2d> jacobian(n);
    for (std::size_t k = 0; k < n; ++k) {
      jacobian[k] = cv::Point2d(vectors[k].u_px - base[k].u_px, vectors[k].v_px - base[k].v_px) / kProbe_deg;
    }
    vectors = base;
    double yaw = 0.0;
    for (int it = 0; it < params.iterations; ++it) {
      const DirectionResult d = findDirection(vectors, camera.principal_point_px, direction);
      std::vector<double> angles;
      if (!d.valid) {
        for (const MotionVector& v : vectors) angles.push_back(vectorAngleDeg(v.u_px, v.v_px));
      }
      const double theta = (d.valid ? d.direction_deg : median(angles)) * core::kDegToRad;
      const cv::Point2d across(std::sin(theta), std::cos(theta));  // unit, perpendicular to (cos, -sin)
      std::vector<double> r(n), j(n);
      for (std::size_t k = 0; k < n; ++k) {
        r[k] = across.dot(cv::Point2d(base[k].u_px, base[k].v_px));
        j[k] = across.dot(jacobian[k]);
      }
      // Tukey-weighted least squares through the origin, from the plain fit; its standard error
      // from the robust scale of the residuals and the weighted information.
      double estimate_deg = 0.0, sigma_deg = std::numeric_limits<double>::quiet_NaN();
      for (int irls = 0; irls < 6; ++irls) {
        std::vector<double> residual(n);
        for (std::size_t k = 0; k < n; ++k) residual[k] = std::abs(r[k] + estimate_deg * j[k]);
        const double scale = std::max(1.4826 * median(residual), 1e-3);
        double num = 0.0, den = 0.0;
        for (std::size_t k = 0; k < n; ++k) {
          const double u = irls == 0 ? 0.0 : residual[k] / (params.tukey_c * scale);
          if (u >= 1.0) continue;
          const double w = (1.0 - u * u) * (1.0 - u * u);
          num += w * j[k] * r[k];
          den += w * j[k] * j[k];
        }
        if (!(den > 0.0)) break;
        estimate_deg = -num / den;
        sigma_deg = scale / std::sqrt(den);
      }
      const bool believed = std::abs(estimate_deg) <= params.max_yaw_deg && std::isfinite(sigma_deg);
      yaw = believed ? estimate_deg : 0.0;
      result.vector_yaw_deg = believed ? estimate_deg : std::numeric_limits<double>::quiet_NaN();
      result.vector_yaw_sigma_deg = believed ? sigma_deg : std::numeric_limits<double>::quiet_NaN();
      result.yaw_prior = CompensationResult::Prior::none;
      if (prior && !believed) {
        yaw = yaw_prior->change_deg;  // the vectors cannot tell: the gyro's alone
        result.yaw_prior = CompensationResult::Prior::alone;
      } else if (prior) {
        // Two measurements of one rotation (both cameras sit on one body): averaged by inverse
        // variance where they agree; where they do not, one is wrong, and the vectors see the pair.
        const double vv = sigma_deg * sigma_deg, gg = yaw_prior->sigma_deg * yaw_prior->sigma_deg;
        if (std::abs(estimate_deg - yaw_prior->change_deg) <= params.yaw_agreement_sigmas * std::sqrt(vv + gg)) {
          yaw = (estimate_deg * gg + yaw_prior->change_deg * vv) / (vv + gg);
          result.yaw_prior = CompensationResult::Prior::fused;
        } else {
          result.yaw_prior = CompensationResult::Prior::refused;
        }
      }
      compensate(yaw);
    }
    result.yaw_change_deg = yaw;
  } else if (prior) {
    // Too few vectors to see the yaw: the gyro's alone.
    compensate(yaw_prior->change_deg);
    result.yaw_change_deg = yaw_prior->change_deg;
    result.yaw_prior = CompensationResult::Prior::alone;
  }

  for (std::size_t k = 0; k < n; ++k) {
    field.blocks[index[k]].u_px = vectors[k].u_px;
    field.blocks[index[k]].v_px = vectors[k].v_px;
  }
  field.direction = findDirection(vectors, camera.principal_point_px, direction);
  for (BlockMotion& b : field.blocks) b.direction_vector = false;
  for (std::size_t k = 0; k < n; ++k) field.blocks[index[k]].direction_vector = field.direction.is_direction_vector[k];
  return result;
}

}  // namespace monoalt::vision
