// Disparity models. The plane model is exact for flat ground (1/depth is affine in the image);
// trees, buildings and moving objects are outliers that the biweight discards.
#include "monoalt/altitude/disparity.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include <Eigen/Dense>

#include "monoalt/core/statistics.hpp"

namespace monoalt::altitude {
namespace {

double median(std::vector<double> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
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
    std::vector<double> sorted = mags;
    std::sort(sorted.begin(), sorted.end());
    r.disparity_px = core::sortedQuantile(sorted, params.quantile);
    r.a = r.disparity_px;
    r.inliers = n;
    return r;
  }
  // Start from the constant surface through the median, then Tukey-biweight IRLS. Coordinates
  // are scaled to hundreds of pixels so the quadratic terms stay well conditioned.
  // The quadratic needs twice its 6 terms to stay robust; with fewer vectors it falls back to the plane.
  const bool quadratic = params.model == DisparityModel::quadratic && n >= 12;
  const int terms = quadratic ? 6 : 3;
  Eigen::VectorXd coef = Eigen::VectorXd::Zero(terms);
  coef(0) = median(mags);
  Eigen::MatrixXd A(n, terms);
  Eigen::VectorXd y(n), w(n), res(n);
  for (int i = 0; i < n; ++i) {
    const double x = xs[static_cast<std::size_t>(i)] / 100.0;
    const double v = ys[static_cast<std::size_t>(i)] / 100.0;
    A(i, 0) = 1.0;
    A(i, 1) = x;
    A(i, 2) = v;
    if (quadratic) {
      A(i, 3) = x * x;
      A(i, 4) = x * v;
      A(i, 5) = v * v;
    }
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
    if ((w.array() > 0.0).count() < std::max(params.min_vectors, 2 * terms)) break;
    const Eigen::MatrixXd Aw = A.array().colwise() * w.array();
    const Eigen::MatrixXd normal = A.transpose() * Aw;
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(normal);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 1e-9 * normal.trace()).all()) {
      // Degenerate geometry (all vectors on a line): fall back to a weighted constant.
      coef.setZero();
      coef(0) = (w.array() * y.array()).sum() / std::max(w.sum(), 1e-12);
      continue;
    }
    coef = ldlt.solve(Aw.transpose() * y);
  }
  res = y - A * coef;
  r.inliers = 0;
  for (int i = 0; i < n; ++i) r.inliers += std::abs(res(i)) < params.tukey_c * scale ? 1 : 0;
  r.residual_scale_px = scale;
  r.a = coef(0);
  r.b = coef(1) / 100.0;
  r.c = coef(2) / 100.0;
  r.disparity_px = coef(0);
  r.valid = r.inliers >= params.min_vectors && r.disparity_px > 0.0 && std::isfinite(r.disparity_px);
  return r;
}

}  // namespace monoalt::altitude
