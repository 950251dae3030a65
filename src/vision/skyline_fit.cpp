// Robust line fits to edge points (weighted total least squares, Tukey IRLS), and the winning
// candidate's refit to sub-pixel edge points of the full-resolution input.
#include "vision/skyline_fit.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace monoalt::vision::skyline_detail {

namespace {

/// Weighted orthogonal (total least squares) fit, so the result turns with the image exactly.
bool fitLine(const std::vector<cv::Point2d>& pts, const std::vector<double>& w, const cv::Point2d& centre, Line& out) {
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    sw += w[i];
    sx += w[i] * pts[i].x;
    sy += w[i] * pts[i].y;
  }
  if (sw <= 0.0) return false;
  const double mx = sx / sw, my = sy / sw;
  double cxx = 0.0, cxy = 0.0, cyy = 0.0;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const double dx = pts[i].x - mx, dy = pts[i].y - my;
    cxx += w[i] * dx * dx;
    cxy += w[i] * dx * dy;
    cyy += w[i] * dy * dy;
  }
  const double t = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);  // principal axis (cos t, sin t)
  double ux = std::cos(t), uy = std::sin(t);
  if (ux < 0.0) {
    ux = -ux;
    uy = -uy;
  }
  out.phi = std::atan2(-uy, ux);
  out.rho = (mx - centre.x) * std::sin(out.phi) + (my - centre.y) * std::cos(out.phi);
  return true;
}

}  // namespace

Line tukeyFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& strength, const cv::Point2d& centre,
              double scale_px, Line line, std::vector<double>& w, int iterations) {
  w.resize(pts.size());
  for (int it = 0; it < iterations; ++it) {
    const double sp = std::sin(line.phi), cp = std::cos(line.phi), inv = 1.0 / scale_px;
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const double u = ((pts[k].x - centre.x) * sp + (pts[k].y - centre.y) * cp - line.rho) * inv;
      w[k] = std::abs(u) < 1.0 ? strength[k] * (1.0 - u * u) * (1.0 - u * u) : 0.0;
    }
    Line next;
    if (!fitLine(pts, w, centre, next)) break;
    line = next;
  }
  return line;
}

namespace {

/// Tukey IRLS with its scale from the residuals (MAD), never below `min_scale_px`.
Line adaptiveTukeyFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& strength,
                      const cv::Point2d& centre, double min_scale_px, Line line, std::vector<double>& w,
                      std::vector<double>& tmp, double& scale_px) {
  scale_px = min_scale_px;
  for (int it = 0; it < 6; ++it) {
    tmp.clear();
    const double sp = std::sin(line.phi), cp = std::cos(line.phi);
    for (const cv::Point2d& p : pts) tmp.push_back(std::abs((p.x - centre.x) * sp + (p.y - centre.y) * cp - line.rho));
    if (tmp.empty()) break;
    std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
    scale_px = std::max(min_scale_px, 4.685 * 1.4826 * tmp[tmp.size() / 2]);
    line = tukeyFit(pts, strength, centre, scale_px, line, w, 1);
  }
  return line;
}

/// Inliers (within scale_px) of ws.points_ to `line`, their residual RMS and the lag-one
/// correlation of their residuals along the line (samples `stride_px` apart).
void inlierStats(const Line& line, const cv::Point2d& centre, double scale_px, double stride_px, SkylineWorkspace& ws,
                 Refit& r) {
  double sq = 0.0;
  int inl = 0;
  std::vector<cv::Point2d>& along = ws.along_;  // (position along the line, residual) of the inliers
  along.clear();
  const cv::Point2d dir(std::cos(line.phi), -std::sin(line.phi));
  for (const cv::Point2d& p : ws.points_) {
    const double res = residual(p, line, centre);
    if (std::abs(res) < scale_px) {
      ++inl;
      sq += res * res;
      along.emplace_back((p - centre).dot(dir), res);
    }
  }
  r.inliers = inl;
  r.rms_px = inl > 0 ? std::sqrt(sq / inl) : 0.0;
  std::sort(along.begin(), along.end(), [](const cv::Point2d& a, const cv::Point2d& b) { return a.x < b.x; });
  double mean = 0.0;
  for (const cv::Point2d& a : along) mean += a.y;
  mean = along.empty() ? 0.0 : mean / static_cast<double>(along.size());
  double num = 0.0, den = 0.0;
  int pairs = 0;
  for (std::size_t k = 0; k < along.size(); ++k) {
    const double dk = along[k].y - mean;
    den += dk * dk;
    if (k > 0 && along[k].x - along[k - 1].x <= 1.5 * stride_px) {
      num += dk * (along[k - 1].y - mean);
      ++pairs;
    }
  }
  r.residual_correlation = pairs >= 8 && den > 0.0 ? num / den * static_cast<double>(along.size()) / pairs : 0.0;
}

}  // namespace

Refit refitOnInput(const cv::Mat& image, const Geometry& geo, const Radial& radial, const SkylineParams& params,
                   const Line& fine_line, const LocalEdge& edge, SkylineWorkspace& ws) {
  Refit r;
  Line line = fine_line;
  std::array<float, 3> coef{};
  if (image.channels() == 3) {
    coef = {static_cast<float>(0.114 * edge.wg + edge.wb), static_cast<float>(0.587 * edge.wg),
            static_cast<float>(0.299 * edge.wg - edge.wb)};
  } else {
    coef = {edge.wg >= 0.0 ? 1.0f : -1.0f, 0.0f, 0.0f};
  }
  double scale_px = params.inlier_tolerance_px;
  // A boundary seen in texture only (grey sky over a field as bright) has no step to locate on
  // the full-resolution image: its fine-grid fit stands.
  const double colour_part = std::hypot(edge.wg, edge.wb);
  // The wide passes pull the line onto the edge from every other position; the last one, every
  // 4 px, is the fit.
  constexpr std::array<double, 3> kBands{12.0, 6.0, 4.0}, kStrides{8.0, 8.0, 4.0};
  for (std::size_t pass = 0; pass < kBands.size() && colour_part > 0.7; ++pass) {
    r.samples = fullEdgePoints(image, geo, radial, line, coef, kBands[pass], kStrides[pass], 0.5 * params.min_step, ws);
    if (ws.points_.size() < 4) break;
    line = adaptiveTukeyFit(ws.points_, ws.strengths_, geo.centre, params.inlier_tolerance_px, line, ws.weights_,
                            ws.residuals_, scale_px);
  }
  // The sub-pixel fit refines the line; if it wandered off to another edge, the fine fit stands.
  if (std::abs(line.phi - fine_line.phi) * kDegPerRad > 3.0 || std::abs(line.rho - fine_line.rho) > 10.0) {
    line = fine_line;
  }
  // Without a pass (a texture-only boundary), the points are those the candidates' scoring left.
  r.edge_points = static_cast<int>(ws.points_.size());
  inlierStats(line, geo.centre, scale_px, kStrides.back(), ws, r);
  r.line = line;
  return r;
}

}  // namespace monoalt::vision::skyline_detail
