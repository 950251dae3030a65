// Disparity models. The plane model is exact for flat ground (1/depth is affine in the image);
// trees, buildings and moving objects are outliers that the biweight discards.
#include "monoalt/altitude/disparity.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "monoalt/core/statistics.hpp"
#include "monoalt/core/units.hpp"

namespace monoalt::altitude {
namespace {

/// Median of v (reordered).
double median(std::vector<double>& v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  return 0.5 * (*mid + *std::max_element(v.begin(), mid));
}

/// The weighted normal equations' upper triangle and right-hand side over the n rows of `design`
/// (kTerms per row; rows of weight 0 skipped). A compile-time row length lets the compiler unroll
/// the products: the same operations in the same order as a loop over the terms.
template <int kTerms>
void accumulateNormal(const std::vector<double>& design, const std::vector<double>& weights,
                      const std::vector<double>& mags, int n, double (&normal_sums)[6][6], double (&rhs_sums)[6]) {
  for (int i = 0; i < n; ++i) {
    const double w = weights[static_cast<std::size_t>(i)];
    if (w == 0.0) continue;
    const double* a = &design[static_cast<std::size_t>(i) * kTerms];
    const double y = mags[static_cast<std::size_t>(i)];
    for (int j = 0; j < kTerms; ++j) {
      const double wa = w * a[j];
      for (int k = j; k < kTerms; ++k) normal_sums[j][k] += wa * a[k];
      rhs_sums[j] += wa * y;
    }
  }
}

}  // namespace

double alongTrackPx(double u_px, double v_px, double direction_deg) {
  const double t = direction_deg * core::kPi / 180.0;
  return u_px * std::cos(t) - v_px * std::sin(t);
}

DisparityResult estimateDisparity(const vision::MotionField& field, cv::Point2d principal_point_px,
                                  const DisparityParams& params) {
  DisparityWorkspace ws;
  return estimateDisparity(field, principal_point_px, params, ws);
}

DisparityResult estimateDisparity(const vision::MotionField& field, cv::Point2d principal_point_px,
                                  const DisparityParams& params, DisparityWorkspace& ws) {
  DisparityResult r;
  // Room for every block once: the number of direction vectors varies from pair to pair.
  for (std::vector<double>* v : {&ws.mags, &ws.xs, &ws.ys, &ws.weights, &ws.scratch}) {
    v->clear();
    v->reserve(field.blocks.size());
  }
  ws.design.reserve(6 * field.blocks.size());
  for (const auto& b : field.blocks) {
    if (!b.direction_vector) continue;
    ws.mags.push_back(alongTrackPx(b.u_px, b.v_px, field.direction.direction_deg));
    // Coordinates scaled to hundreds of pixels so the quadratic terms stay well conditioned.
    ws.xs.push_back((b.centre_px.x - principal_point_px.x) / 100.0);
    ws.ys.push_back((b.centre_px.y - principal_point_px.y) / 100.0);
  }
  const auto n = static_cast<int>(ws.mags.size());
  if (n < params.min_vectors) return r;
  if (params.model == DisparityModel::paper) {
    r.valid = true;
    ws.scratch = ws.mags;
    std::sort(ws.scratch.begin(), ws.scratch.end());
    r.disparity_px = core::sortedQuantile(ws.scratch, params.quantile);
    r.a = r.disparity_px;
    r.inliers = n;
    return r;
  }
  // Start from the constant surface through the median, then Tukey-biweight IRLS on the normal
  // equations (at most 6 unknowns: fixed-size storage, no allocation).
  // The quadratic needs twice its 6 terms to stay robust; with fewer vectors it falls back to the plane.
  const bool quadratic = params.model == DisparityModel::quadratic && n >= 12;
  const int terms = quadratic ? 6 : 3;
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 6, 1>;
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;
  // The design matrix, row i = (1, x, y[, x^2, x y, y^2]), in the workspace (terms per row).
  ws.design.resize(static_cast<std::size_t>(n) * static_cast<std::size_t>(terms));
  for (int i = 0; i < n; ++i) {
    double* a = &ws.design[static_cast<std::size_t>(i) * static_cast<std::size_t>(terms)];
    const double x = ws.xs[static_cast<std::size_t>(i)];
    const double v = ws.ys[static_cast<std::size_t>(i)];
    a[0] = 1.0;
    a[1] = x;
    a[2] = v;
    if (quadratic) {
      a[3] = x * x;
      a[4] = x * v;
      a[5] = v * v;
    }
  }
  Vector coef = Vector::Zero(terms);
  auto residual = [&](int i) {
    const double* a = &ws.design[static_cast<std::size_t>(i) * static_cast<std::size_t>(terms)];
    double fit = 0.0;
    for (int j = 0; j < terms; ++j) fit += a[j] * coef(j);
    return ws.mags[static_cast<std::size_t>(i)] - fit;
  };
  ws.scratch = ws.mags;
  coef(0) = median(ws.scratch);
  ws.weights.resize(static_cast<std::size_t>(n));
  double scale = params.min_scale_px;
  for (int it = 0; it < params.irls_iterations; ++it) {
    // Each residual once: held in `weights` until its weight replaces it.
    ws.scratch.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const double e = residual(i);
      ws.weights[static_cast<std::size_t>(i)] = e;
      ws.scratch[static_cast<std::size_t>(i)] = std::abs(e);
    }
    scale = std::max(params.min_scale_px, 1.4826 * median(ws.scratch));
    const double cut = params.tukey_c * scale;
    int weighted = 0;
    for (int i = 0; i < n; ++i) {
      const double u = ws.weights[static_cast<std::size_t>(i)] / cut;
      const double w = std::abs(u) < 1.0 ? (1.0 - u * u) * (1.0 - u * u) : 0.0;
      ws.weights[static_cast<std::size_t>(i)] = w;
      weighted += w > 0.0 ? 1 : 0;
    }
    if (weighted < std::max(params.min_vectors, 2 * terms)) break;
    // Weighted normal equations (upper triangle, then mirrored). With a[0] = 1, normal_sums[0][0]
    // is the sum of the weights and rhs_sums[0] that of the weighted magnitudes.
    double normal_sums[6][6] = {}, rhs_sums[6] = {};
    if (quadratic) {
      accumulateNormal<6>(ws.design, ws.weights, ws.mags, n, normal_sums, rhs_sums);
    } else {
      accumulateNormal<3>(ws.design, ws.weights, ws.mags, n, normal_sums, rhs_sums);
    }
    Matrix normal(terms, terms);
    Vector rhs(terms);
    for (int j = 0; j < terms; ++j) {
      rhs(j) = rhs_sums[j];
      for (int k = j; k < terms; ++k) normal(j, k) = normal(k, j) = normal_sums[j][k];
    }
    const Eigen::LDLT<Matrix> ldlt(normal);
    if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().array() > 1e-9 * normal.trace()).all()) {
      // Degenerate geometry (all vectors on a line): fall back to a weighted constant.
      coef.setZero();
      coef(0) = rhs_sums[0] / std::max(normal_sums[0][0], 1e-12);
      continue;
    }
    coef = ldlt.solve(rhs);
  }
  r.inliers = 0;
  for (int i = 0; i < n; ++i) r.inliers += std::abs(residual(i)) < params.tukey_c * scale ? 1 : 0;
  r.residual_scale_px = scale;
  r.a = coef(0);
  r.b = coef(1) / 100.0;
  r.c = coef(2) / 100.0;
  r.disparity_px = coef(0);
  r.valid = r.inliers >= params.min_vectors && r.disparity_px > 0.0 && std::isfinite(r.disparity_px);
  return r;
}

}  // namespace monoalt::altitude
