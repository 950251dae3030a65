// Disparity models. The plane model is exact for flat ground (1/depth is affine in the image);
// trees, buildings and moving objects are outliers that the biweight discards.
#include "monoalt/altitude/disparity.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>

namespace monoalt::altitude {
namespace {

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * double(v.size() - 1);
  const auto i = static_cast<std::size_t>(std::floor(pos));
  const std::size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - double(i)) * (v[j] - v[i]);
}

}  // namespace

double alongTrackPx(double u_px, double v_px, double direction_deg) {
  const double t = direction_deg * std::numbers::pi / 180.0;
  return u_px * std::cos(t) - v_px * std::sin(t);
}

DisparityResult estimateDisparity(const vision::MotionField& field, cv::Point2d principal_point_px,
                                  const DisparityParams& params) {
  DisparityResult r;
  std::vector<double> mags, xs, ys;
  for (const auto& b : field.blocks) {
    if (!b.direction_vector) continue;
    mags.push_back(alongTrackPx(b.u_px, b.v_px, field.direction.direction_deg));
    xs.push_back(b.centre_px.x - principal_point_px.x);
    ys.push_back(b.centre_px.y - principal_point_px.y);
  }
  const auto n = static_cast<int>(mags.size());
  if (n < params.min_vectors) return r;
  if (params.model == DisparityModel::paper) {
    r.valid = true;
    r.disparity_px = quantile(mags, params.quantile);
    r.a = r.disparity_px;
    r.inliers = n;
    return r;
  }
  // Start from the constant plane through the median, then Tukey-biweight IRLS.
  Eigen::Vector3d coef(median(mags), 0.0, 0.0);
  Eigen::MatrixXd A(n, 3);
  Eigen::VectorXd y(n), w(n), res(n);
  for (int i = 0; i < n; ++i) {
    A(i, 0) = 1.0;
    A(i, 1) = xs[static_cast<std::size_t>(i)];
    A(i, 2) = ys[static_cast<std::size_t>(i)];
    y(i) = mags[static_cast<std::size_t>(i)];
  }
  double scale = params.min_scale_px;
  for (int it = 0; it < params.irls_iterations; ++it) {
    res = y - A * coef;
    std::vector<double> absres(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) absres[static_cast<std::size_t>(i)] = std::abs(res(i));
    scale = std::max(params.min_scale_px, 1.4826 * median(absres));
    const double cut = params.tukey_c * scale;
    for (int i = 0; i < n; ++i) {
      const double u = res(i) / cut;
      w(i) = std::abs(u) < 1.0 ? (1.0 - u * u) * (1.0 - u * u) : 0.0;
    }
    if ((w.array() > 0.0).count() < params.min_vectors) break;
    const Eigen::MatrixXd Aw = A.array().colwise() * w.array();
    const Eigen::Matrix3d normal = A.transpose() * Aw;
    if (std::abs(normal.determinant()) < 1e-9) {
      // Degenerate geometry (all vectors on a line): fall back to a weighted constant.
      coef = Eigen::Vector3d((w.array() * y.array()).sum() / std::max(w.sum(), 1e-12), 0.0, 0.0);
      continue;
    }
    coef = normal.ldlt().solve(Aw.transpose() * y);
  }
  res = y - A * coef;
  r.inliers = 0;
  for (int i = 0; i < n; ++i) r.inliers += std::abs(res(i)) < params.tukey_c * scale ? 1 : 0;
  r.residual_scale_px = scale;
  r.a = coef(0);
  r.b = coef(1);
  r.c = coef(2);
  r.disparity_px = coef(0);
  r.valid = r.inliers >= params.min_vectors && r.disparity_px > 0.0 && std::isfinite(r.disparity_px);
  return r;
}

}  // namespace monoalt::altitude
