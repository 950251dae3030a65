// Skyline detection: a two-region line search on a coarse grid, then edge points fitted robustly.
#include "monoalt/vision/skyline.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

namespace monoalt::vision {

const char* skylineStatusName(SkylineStatus s) {
  switch (s) {
    case SkylineStatus::ok: return "ok";
    case SkylineStatus::bad_input: return "bad_input";
    case SkylineStatus::dark: return "dark";
    case SkylineStatus::no_split: return "no_split";
    case SkylineStatus::weak_edge: return "weak_edge";
    case SkylineStatus::low_contrast: return "low_contrast";
    case SkylineStatus::sky_textured: return "sky_textured";
    case SkylineStatus::low_confidence: return "low_confidence";
  }
  return "unknown";
}

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr int kFeatures = 3;  // grey, blueness (B - R), texture
constexpr int kMoments = 10;  // n, 3 sums, 6 products
// Regularises a region's covariance: a flat sky would otherwise have log det -> -infinity and
// win any split that isolates a few uniform cells. About 2 grey levels of noise.
constexpr double kCovarianceFloor = 4.0;

/// Mean and covariance (00, 01, 02, 11, 12, 22) of a region from its moment sums.
struct Region {
  double n = 0.0;
  std::array<double, kFeatures> mean{};
  std::array<double, 6> cov{};
};

Region regionFrom(const double* m) {
  Region r;
  r.n = m[0];
  if (r.n <= 0.0) return r;
  for (int f = 0; f < kFeatures; ++f) r.mean[f] = m[1 + f] / r.n;
  int k = 0;
  for (int a = 0; a < kFeatures; ++a) {
    for (int b = a; b < kFeatures; ++b, ++k) r.cov[k] = m[4 + k] / r.n - r.mean[a] * r.mean[b];
  }
  return r;
}

double logDet(const Region& r) {
  const double a = r.cov[0] + kCovarianceFloor, b = r.cov[1], c = r.cov[2];
  const double d = r.cov[3] + kCovarianceFloor, e = r.cov[4], f = r.cov[5] + kCovarianceFloor;
  const double det = a * (d * f - e * e) - b * (b * f - e * c) + c * (b * e - d * c);
  return std::log(std::max(det, 1e-12));
}

/// Line in full-frame pixels: direction u = (cos phi, -sin phi), downward normal g = (sin phi,
/// cos phi), points p with (p - centre) . g = rho. phi > 0 raises the right end (SPEC section 2).
struct Line {
  double phi = 0.0;
  double rho = 0.0;
};

/// Fine-grid cell (i, j) <-> full-frame pixel, pixel centres at integer coordinates.
struct Grid {
  double ax = 1.0, bx = 0.0, ay = 1.0, by = 0.0;
  int nx = 0, ny = 0;
  double toFrameX(double i) const { return ax * i + bx; }
  double toFrameY(double j) const { return ay * j + by; }
  double toFineX(double x) const { return (x - bx) / ax; }
  double toFineY(double y) const { return (y - by) / ay; }
};

float sampleBilinear(const cv::Mat& m, double x, double y) {
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = m.ptr<float>(y0);
  const float* r1 = m.ptr<float>(y1);
  const float top = r0[x0] + fx * (r0[x1] - r0[x0]);
  const float bottom = r1[x0] + fx * (r1[x1] - r1[x0]);
  return top + fy * (bottom - top);
}

/// sum[k] += src[k]; OpenCV's portable SIMD, since -O2 does not vectorise an unknown trip count.
void addRow(const std::uint8_t* src, std::uint16_t* sum, int n) {
  int k = 0;
#if CV_SIMD128
  for (; k + 16 <= n; k += 16) {
    cv::v_uint16x8 lo, hi;
    cv::v_expand(cv::v_load(src + k), lo, hi);
    cv::v_store(sum + k, cv::v_load(sum + k) + lo);
    cv::v_store(sum + k + 8, cv::v_load(sum + k + 8) + hi);
  }
#endif
  for (; k < n; ++k) sum[k] = static_cast<std::uint16_t>(sum[k] + src[k]);
}

/// Weighted orthogonal (total least squares) fit, so the result turns with the image exactly.
bool fitLine(const std::vector<cv::Point2d>& pts, const std::vector<double>& w, const cv::Point2d& centre,
             Line& out) {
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
  // Principal axis angle of the scatter; the line direction is (cos t, sin t) in image axes.
  const double t = 0.5 * std::atan2(2.0 * cxy, cxx - cyy);
  double ux = std::cos(t), uy = std::sin(t);
  if (ux < 0.0) {
    ux = -ux;
    uy = -uy;
  }
  out.phi = std::atan2(-uy, ux);
  out.rho = (mx - centre.x) * std::sin(out.phi) + (my - centre.y) * std::cos(out.phi);
  return true;
}

/// Signed distance of p from the line with normal (sp, cp) = (sin phi, cos phi).
double residual(const cv::Point2d& p, double sp, double cp, double rho, const cv::Point2d& centre) {
  return (p.x - centre.x) * sp + (p.y - centre.y) * cp - rho;
}

double residual(const cv::Point2d& p, const Line& l, const cv::Point2d& centre) {
  return residual(p, std::sin(l.phi), std::cos(l.phi), l.rho, centre);
}

/// Edge points across `line`: along it every fine cell, the strongest sky-to-ground step of the
/// projection within +-band cells. Returns the number of positions searched.
int findEdgePoints(const cv::Mat& proj, const Grid& grid, const cv::Point2d& centre, const Line& line,
                   int band, double cell_px, double min_step, std::vector<cv::Point2d>& pts,
                   std::vector<double>& weights) {
  pts.clear();
  weights.clear();
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = std::hypot(centre.x + 1.0, centre.y + 1.0);
  const int n_profile = 2 * band + 3;  // s = -band-1 .. band+1 cells
  std::array<float, 64> prof{};
  if (n_profile > static_cast<int>(prof.size())) return 0;
  int samples = 0;
  const double max_i = grid.nx - 1.0, max_j = grid.ny - 1.0;
  for (double t = -half; t <= half; t += cell_px) {
    const double px = centre.x + line.rho * sp + t * cp;
    const double py = centre.y + line.rho * cp - t * sp;
    // Whole profile inside the grid, else the position is not counted at all.
    const double s_end = (band + 1) * cell_px;
    const double i0 = grid.toFineX(px - s_end * sp), j0 = grid.toFineY(py - s_end * cp);
    const double i1 = grid.toFineX(px + s_end * sp), j1 = grid.toFineY(py + s_end * cp);
    if (std::min(i0, i1) < 0.0 || std::max(i0, i1) > max_i || std::min(j0, j1) < 0.0 || std::max(j0, j1) > max_j) {
      continue;
    }
    ++samples;
    for (int k = 0; k < n_profile; ++k) {
      const double s = (k - band - 1) * cell_px;
      prof[k] = sampleBilinear(proj, grid.toFineX(px + s * sp), grid.toFineY(py + s * cp));
    }
    // Step between profile samples k-1 and k, two samples either side: sky side is positive.
    int best_k = -1;
    float best = 0.0f;
    std::array<float, 64> step{};
    for (int k = 2; k + 1 < n_profile; ++k) {
      step[k] = 0.5f * ((prof[k - 1] + prof[k - 2]) - (prof[k] + prof[k + 1]));
      if (step[k] > best) {
        best = step[k];
        best_k = k;
      }
    }
    // A maximum on the band's end may be a stronger edge outside it: not located.
    if (best_k <= 2 || best_k + 2 >= n_profile || best < min_step) continue;
    const double a = step[best_k - 1], b = step[best_k], c = step[best_k + 1];
    const double denom = a - 2.0 * b + c;
    const double delta = denom < 0.0 ? std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) : 0.0;
    const double s_edge = (best_k - band - 1 - 0.5 + delta) * cell_px;
    pts.emplace_back(px + s_edge * sp, py + s_edge * cp);
    weights.push_back(best);
  }
  return samples;
}

/// Deterministic RANSAC over pairs half the list apart (long baselines), then refits on inliers.
Line robustFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& w, const cv::Point2d& centre,
               double tol_px, const Line& fallback, std::vector<double>& wk, int& inliers) {
  const std::size_t n = pts.size();
  Line best = fallback;
  inliers = 0;
  if (n < 2) return best;
  const std::size_t gap = std::max<std::size_t>(1, n / 2);
  const std::size_t stride = std::max<std::size_t>(1, (n - gap) / 48);
  double best_score = -1.0;
  for (std::size_t i = 0; i + gap < n; i += stride) {
    const cv::Point2d d = pts[i + gap] - pts[i];
    const double len = std::hypot(d.x, d.y);
    if (len < 1e-6) continue;
    Line cand;
    cand.phi = std::atan2(-(d.x >= 0 ? d.y : -d.y), std::abs(d.x));
    cand.rho = residual(pts[i], Line{cand.phi, 0.0}, centre);
    const double sp = std::sin(cand.phi), cp = std::cos(cand.phi);
    double score = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      if (std::abs(residual(pts[k], sp, cp, cand.rho, centre)) < tol_px) score += w[k];
    }
    if (score > best_score) {
      best_score = score;
      best = cand;
    }
  }
  wk.assign(w.begin(), w.end());
  for (int iter = 0; iter < 3; ++iter) {
    const double sp = std::sin(best.phi), cp = std::cos(best.phi);
    for (std::size_t k = 0; k < n; ++k) wk[k] = std::abs(residual(pts[k], sp, cp, best.rho, centre)) < tol_px ? w[k] : 0.0;
    Line refit;
    if (!fitLine(pts, wk, centre, refit)) break;
    best = refit;
  }
  inliers = 0;
  const double sp = std::sin(best.phi), cp = std::cos(best.phi);
  for (std::size_t k = 0; k < n; ++k) {
    if (std::abs(residual(pts[k], sp, cp, best.rho, centre)) < tol_px) ++inliers;
  }
  return best;
}

}  // namespace

SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& ws) {
  SkylineResult res;
  const int rs = std::max(1, params.row_scale);
  const int cell = std::max(1, params.fine_cell_px);
  const int cf = std::max(1, params.coarse_factor);
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return res;
  const int frame_rows = image.rows * rs;
  // Fine grid: box average over whole input pixels, square cells in full-frame pixels. (OpenCV's
  // INTER_AREA takes ~0.7 ms on a 640x480 BGR frame here; this row-sum version a few percent.)
  const int fxi = cell, fyi = std::max(1, cell / rs);
  Grid grid;
  grid.nx = image.cols / fxi;
  grid.ny = image.rows / fyi;
  const int cnx = grid.nx / cf, cny = grid.ny / cf;
  if (cnx < 4 || cny < 4) return res;
  grid.ax = fxi;
  grid.bx = 0.5 * (fxi - 1);
  grid.ay = rs * fyi;
  grid.by = rs * 0.5 * (fyi - 1) + params.row_offset_px;
  const cv::Point2d centre(0.5 * (image.cols - 1), 0.5 * (frame_rows - 1));
  const bool colour = image.channels() == 3;
  const int ch = image.channels();

  ws.grey_.create(grid.ny, grid.nx, CV_32F);
  ws.blue_.create(grid.ny, grid.nx, CV_32F);
  ws.texture_.create(grid.ny, grid.nx, CV_32F);
  ws.fine_.create(1, grid.nx * fxi * ch, CV_16U);  // one row of column sums
  const int row_len = grid.nx * fxi * ch;
  const float inv_area = 1.0f / static_cast<float>(fxi * fyi);
  for (int j = 0; j < grid.ny; ++j) {
    std::uint16_t* sum = ws.fine_.ptr<std::uint16_t>(0);
    std::fill(sum, sum + row_len, std::uint16_t{0});
    for (int r = 0; r < fyi; ++r) addRow(image.ptr<std::uint8_t>(j * fyi + r), sum, row_len);
    float* g = ws.grey_.ptr<float>(j);
    float* b = ws.blue_.ptr<float>(j);
    for (int i = 0; i < grid.nx; ++i) {
      const std::uint16_t* p = sum + i * fxi * ch;
      if (colour) {
        int bb = 0, gg = 0, rr = 0;
        for (int q = 0; q < fxi; ++q) {
          bb += p[3 * q];
          gg += p[3 * q + 1];
          rr += p[3 * q + 2];
        }
        const float fb = static_cast<float>(bb) * inv_area, fg = static_cast<float>(gg) * inv_area;
        const float fr = static_cast<float>(rr) * inv_area;
        g[i] = 0.114f * fb + 0.587f * fg + 0.299f * fr;
        b[i] = fb - fr;
      } else {
        int v = 0;
        for (int q = 0; q < fxi; ++q) v += p[q];
        g[i] = static_cast<float>(v) * inv_area;
        b[i] = 0.0f;
      }
    }
  }
  for (int j = 0; j < grid.ny; ++j) {
    const float* up = ws.grey_.ptr<float>(std::max(j - 1, 0));
    const float* mid = ws.grey_.ptr<float>(j);
    const float* down = ws.grey_.ptr<float>(std::min(j + 1, grid.ny - 1));
    float* t = ws.texture_.ptr<float>(j);
    for (int i = 0; i < grid.nx; ++i) {
      const int il = std::max(i - 1, 0), ir = std::min(i + 1, grid.nx - 1);
      t[i] = 0.5f * (std::abs(mid[ir] - mid[il]) + std::abs(down[i] - up[i]));
    }
  }

  // Coarse cells: mean features and centres relative to the image centre.
  const int n_cells = cnx * cny;
  ws.cell_x_.assign(n_cells, 0.0f);
  ws.cell_y_.assign(n_cells, 0.0f);
  ws.cell_features_.assign(static_cast<std::size_t>(n_cells) * kFeatures, 0.0f);
  const int used_x = cnx * cf, used_y = cny * cf;  // fine cells beyond these are dropped
  for (int j = 0; j < used_y; ++j) {
    const float* g = ws.grey_.ptr<float>(j);
    const float* b = ws.blue_.ptr<float>(j);
    const float* t = ws.texture_.ptr<float>(j);
    float* row = ws.cell_features_.data() + static_cast<std::size_t>(j / cf) * cnx * kFeatures;
    for (int i = 0; i < used_x; ++i) {
      float* f = row + (i / cf) * kFeatures;
      f[0] += g[i];
      f[1] += b[i];
      f[2] += t[i];
    }
  }
  const float inv = 1.0f / static_cast<float>(cf * cf);
  for (int l = 0; l < cny; ++l) {
    for (int k = 0; k < cnx; ++k) {
      const int c = l * cnx + k;
      for (int f = 0; f < kFeatures; ++f) ws.cell_features_[c * kFeatures + f] *= inv;
      ws.cell_x_[c] = static_cast<float>(grid.toFrameX(k * cf + 0.5 * (cf - 1)) - centre.x);
      ws.cell_y_[c] = static_cast<float>(grid.toFrameY(l * cf + 0.5 * (cf - 1)) - centre.y);
    }
  }

  // Region search: the line whose two sides are best explained by one Gaussian colour/texture
  // model each (maximum likelihood: least n_s log|S_s| + n_g log|S_g|), as in Ettinger et al.'s
  // horizon tracker. Binning cells by their distance along the normal makes every offset of one
  // angle a prefix sum.
  const double bin_px = grid.ax * cf;
  const double half_diag = std::hypot(centre.x + 1.0, centre.y + 1.0);
  const int n_bins = static_cast<int>(std::ceil(2.0 * half_diag / bin_px)) + 1;
  ws.bins_.assign(static_cast<std::size_t>(n_bins + 1) * kMoments, 0.0f);
  const float half_diag_f = static_cast<float>(half_diag), inv_bin = static_cast<float>(1.0 / bin_px);
  // Per-cell moments laid out as the bins are, so binning is ten plain adds. Float is enough:
  // a 1200-cell sum of squares of 8-bit values keeps 7 significant digits.
  ws.cell_moments_.resize(static_cast<std::size_t>(n_cells) * kMoments);
  for (int c = 0; c < n_cells; ++c) {
    const float* f = ws.cell_features_.data() + c * kFeatures;
    float* m = ws.cell_moments_.data() + static_cast<std::size_t>(c) * kMoments;
    m[0] = 1.0f;
    m[1] = f[0];
    m[2] = f[1];
    m[3] = f[2];
    m[4] = f[0] * f[0];
    m[5] = f[0] * f[1];
    m[6] = f[0] * f[2];
    m[7] = f[1] * f[1];
    m[8] = f[1] * f[2];
    m[9] = f[2] * f[2];
  }
  const double min_side = std::max(2.0, params.min_side_fraction * n_cells);
  double best_cost = 0.0;
  bool found = false;
  Line coarse;
  Region best_sky, best_ground;
  const int n_angles = static_cast<int>(std::floor(params.max_roll_deg / params.coarse_step_deg));
  std::array<double, kMoments> acc{}, total{};
  for (int a = -n_angles; a <= n_angles; ++a) {
    const double phi = a * params.coarse_step_deg / kDegPerRad;
    const float sp = static_cast<float>(std::sin(phi)), cp = static_cast<float>(std::cos(phi));
    std::fill(ws.bins_.begin(), ws.bins_.end(), 0.0f);
    for (int c = 0; c < n_cells; ++c) {
      const float s = ws.cell_x_[c] * sp + ws.cell_y_[c] * cp;
      const int bin = std::clamp(static_cast<int>((s + half_diag_f) * inv_bin), 0, n_bins - 1);
      float* m = ws.bins_.data() + static_cast<std::size_t>(bin) * kMoments;
      const float* f = ws.cell_moments_.data() + static_cast<std::size_t>(c) * kMoments;
      for (int q = 0; q < kMoments; ++q) m[q] += f[q];
    }
    total.fill(0.0);
    for (int bin = 0; bin < n_bins; ++bin) {
      for (int q = 0; q < kMoments; ++q) total[q] += ws.bins_[bin * kMoments + q];
    }
    acc.fill(0.0);
    for (int bin = 0; bin + 1 < n_bins; ++bin) {
      for (int q = 0; q < kMoments; ++q) acc[q] += ws.bins_[bin * kMoments + q];
      const double n_sky = acc[0], n_ground = total[0] - acc[0];
      if (n_sky < min_side || n_ground < min_side) continue;
      std::array<double, kMoments> rest{};
      for (int q = 0; q < kMoments; ++q) rest[q] = total[q] - acc[q];
      const Region sky = regionFrom(acc.data()), ground = regionFrom(rest.data());
      const double cost = sky.n * logDet(sky) + ground.n * logDet(ground);
      if (!found || cost < best_cost) {
        found = true;
        best_cost = cost;
        coarse.phi = phi;
        coarse.rho = (bin + 1) * bin_px - half_diag;
        best_sky = sky;
        best_ground = ground;
      }
    }
  }
  if (!found) {
    res.status = SkylineStatus::no_split;
    return res;
  }
  res.coarse_roll_deg = coarse.phi * kDegPerRad;
  res.coarse_offset_px = coarse.rho;

  // Fisher direction of the colour features (grey, blueness): the projection in which the sky/
  // ground step is largest relative to the spread of each side. Unit norm keeps it in grey levels.
  const double s00 = best_sky.cov[0] + best_ground.cov[0] + kCovarianceFloor;
  const double s01 = best_sky.cov[1] + best_ground.cov[1];
  const double s11 = best_sky.cov[3] + best_ground.cov[3] + kCovarianceFloor;
  const double d0 = best_sky.mean[0] - best_ground.mean[0], d1 = best_sky.mean[1] - best_ground.mean[1];
  const double det = s00 * s11 - s01 * s01;
  double w0 = (s11 * d0 - s01 * d1) / det, w1 = (s00 * d1 - s01 * d0) / det;
  const double wn = std::hypot(w0, w1);
  if (wn <= 0.0) {
    res.status = SkylineStatus::weak_edge;
    return res;
  }
  w0 /= wn;
  w1 /= wn;
  {
    const double n = best_sky.n + best_ground.n;
    const double p00 = (best_sky.n * best_sky.cov[0] + best_ground.n * best_ground.cov[0]) / n + 1.0;
    const double p01 = (best_sky.n * best_sky.cov[1] + best_ground.n * best_ground.cov[1]) / n;
    const double p11 = (best_sky.n * best_sky.cov[3] + best_ground.n * best_ground.cov[3]) / n + 1.0;
    const double var = w0 * w0 * p00 + 2.0 * w0 * w1 * p01 + w1 * w1 * p11;
    res.separation = (w0 * d0 + w1 * d1) / std::sqrt(std::max(var, 1e-9));
  }
  ws.projection_.create(grid.ny, grid.nx, CV_32F);
  const float fw0 = static_cast<float>(w0), fw1 = static_cast<float>(w1);
  for (int j = 0; j < grid.ny; ++j) {
    const float* g = ws.grey_.ptr<float>(j);
    const float* b = ws.blue_.ptr<float>(j);
    float* p = ws.projection_.ptr<float>(j);
    for (int i = 0; i < grid.nx; ++i) p[i] = fw0 * g[i] + fw1 * b[i];
  }

  // Edge refinement: a wide search around the region line, then a narrow one around its fit.
  const double step_px = grid.ax;
  const double min_step = params.min_step;
  const double tol = params.inlier_tolerance_px;
  Line line = coarse;
  int inliers = 0;
  int samples = findEdgePoints(ws.projection_, grid, centre, line, params.search_band_cells, step_px, min_step,
                               ws.points_, ws.weights_);
  line = robustFit(ws.points_, ws.weights_, centre, 2.0 * tol, line, ws.fit_weights_, inliers);
  samples = findEdgePoints(ws.projection_, grid, centre, line, params.refine_band_cells, step_px, min_step,
                           ws.points_, ws.weights_);
  line = robustFit(ws.points_, ws.weights_, centre, tol, line, ws.fit_weights_, inliers);
  res.roll_deg = line.phi * kDegPerRad;
  res.horizon_offset_px = line.rho;
  res.edge_points = static_cast<int>(ws.points_.size());
  res.inliers = inliers;
  res.samples = samples;
  res.coverage = samples > 0 ? static_cast<double>(inliers) / samples : 0.0;
  double sq = 0.0;
  const double line_sp = std::sin(line.phi), line_cp = std::cos(line.phi);
  for (const cv::Point2d& p : ws.points_) {
    const double r = residual(p, line_sp, line_cp, line.rho, centre);
    if (std::abs(r) < tol) sq += r * r;
  }
  res.rms_px = inliers > 0 ? std::sqrt(sq / inliers) : 0.0;

  // Side statistics about the final line; cells on the boundary itself are left out.
  {
    const float sp = static_cast<float>(std::sin(line.phi)), cp = static_cast<float>(std::cos(line.phi));
    double n_s = 0, n_g = 0, g_s = 0, g_g = 0, t_s = 0, t_g = 0;
    int above = 0;
    for (int c = 0; c < n_cells; ++c) {
      const double s = ws.cell_x_[c] * sp + ws.cell_y_[c] * cp - line.rho;
      const float* f = ws.cell_features_.data() + c * kFeatures;
      if (s < 0.0) ++above;
      if (std::abs(s) < bin_px) continue;
      if (s < 0.0) {
        n_s += 1;
        g_s += f[0];
        t_s += f[2];
      } else {
        n_g += 1;
        g_g += f[0];
        t_g += f[2];
      }
    }
    res.sky_fraction = static_cast<double>(above) / n_cells;
    res.sky_mean_grey = n_s > 0 ? g_s / n_s : 0.0;
    res.ground_mean_grey = n_g > 0 ? g_g / n_g : 0.0;
    res.sky_texture = n_s > 0 ? t_s / n_s : 0.0;
    res.ground_texture = n_g > 0 ? t_g / n_g : 0.0;
  }

  const double coverage_score = std::clamp((res.coverage - 0.2) / 0.6, 0.0, 1.0);
  const double contrast_score = std::clamp((res.separation - 1.0) / 2.0, 0.0, 1.0);
  res.confidence = coverage_score * contrast_score;
  if (std::max(res.sky_mean_grey, res.ground_mean_grey) < params.dark_level) {
    res.status = SkylineStatus::dark;
  } else if (inliers < 8 || res.coverage < params.min_coverage) {
    res.status = SkylineStatus::weak_edge;
  } else if (res.separation < params.min_separation) {
    res.status = SkylineStatus::low_contrast;
  } else if (res.sky_texture > params.max_sky_texture_ratio * res.ground_texture + 0.5) {
    res.status = SkylineStatus::sky_textured;
  } else if (res.confidence < params.min_confidence) {
    res.status = SkylineStatus::low_confidence;
  } else {
    res.status = SkylineStatus::ok;
    res.valid = true;
  }
  if (!res.valid) res.confidence = std::min(res.confidence, 0.5 * params.min_confidence);
  return res;
}

}  // namespace monoalt::vision
