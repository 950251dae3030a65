// Skyline detection: Hough vote of straight edges, candidates judged by the regions either side,
// the winner refitted to sub-pixel edge points of the full-resolution image (Tukey IRLS).
#include "monoalt/vision/skyline.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include <opencv2/core/hal/intrin.hpp>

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
constexpr int kCellPx = 4;           // fine grid cell, full-frame px
constexpr double kHoughRhoPx = 4.0;  // accumulator offset bin
constexpr int kHoughSpread = 3;      // a cell votes for its gradient angle +-3 degrees
constexpr double kBandPx = 64.0;     // side statistics within this distance of the line
constexpr double kGapPx = 8.0;
constexpr double kFarStripPx = 96.0;  // sky test: the strip of the support circle farthest above       // ... and beyond this one (the boundary itself left out)

/// Line in full-frame pixels: downward normal n = (sin phi, cos phi), points p with
/// (p - centre) . n = rho. phi > 0 raises the right end (SPEC section 2).
struct Line {
  double phi = 0.0;
  double rho = 0.0;
};

/// Input pixels, fine (4-px) and coarse (8-px) grid cells and full-frame pixels.
struct Geometry {
  int rs = 1;
  double row_offset = 0.0;
  cv::Point2d centre;
  int fxi = kCellPx, fyi = kCellPx;  // input pixels per fine cell
  int nx = 0, ny = 0;                // fine grid
  double fineX(double i) const { return fxi * i + 0.5 * (fxi - 1); }
  double fineY(double j) const { return rs * (fyi * j + 0.5 * (fyi - 1)) + row_offset; }
  double toFineI(double x) const { return (x - 0.5 * (fxi - 1)) / fxi; }
  double toFineJ(double y) const { return ((y - row_offset) / rs - 0.5 * (fyi - 1)) / fyi; }
  double toInputX(double x) const { return x; }
  double toInputY(double y) const { return (y - row_offset) / rs; }
};

/// Rotation-invariant evidence weight: 1 near the centre, 0 beyond the support radius.
struct Radial {
  double r_full = 0.0, r_zero = 0.0;
  double operator()(double dx, double dy) const {
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r <= r_full) return 1.0;
    if (r >= r_zero) return 0.0;
    return (r_zero - r) / (r_zero - r_full);
  }
  /// Half-length of the chord of the support circle at distance rho from the centre.
  double halfChord(double rho) const { return std::sqrt(std::max(0.0, r_zero * r_zero - rho * rho)); }
};

float sampleBilinear(const cv::Mat& m, double x, double y) {
  x = std::clamp(x, 0.0, m.cols - 1.001);
  y = std::clamp(y, 0.0, m.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = m.ptr<float>(y0) + x0;
  const float* r1 = m.ptr<float>(y0 + 1) + x0;
  const float top = r0[0] + fx * (r0[1] - r0[0]);
  const float bottom = r1[0] + fx * (r1[1] - r1[0]);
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

/// Grey and blueness (B - R) averaged over fine cells, and their texture (mean |gradient|).
void buildFineGrid(const cv::Mat& image, const Geometry& geo, SkylineWorkspace& ws) {
  const int ch = image.channels();
  const bool colour = ch == 3;
  ws.grey_.create(geo.ny, geo.nx, CV_32F);
  ws.blue_.create(geo.ny, geo.nx, CV_32F);
  ws.texture_.create(geo.ny, geo.nx, CV_32F);
  const int row_len = geo.nx * geo.fxi * ch;
  ws.sums_.create(1, row_len, CV_16U);
  const float inv_area = 1.0f / static_cast<float>(geo.fxi * geo.fyi);
  for (int j = 0; j < geo.ny; ++j) {
    std::uint16_t* sum = ws.sums_.ptr<std::uint16_t>(0);
    std::fill(sum, sum + row_len, std::uint16_t{0});
    for (int r = 0; r < geo.fyi; ++r) addRow(image.ptr<std::uint8_t>(j * geo.fyi + r), sum, row_len);
    float* g = ws.grey_.ptr<float>(j);
    float* b = ws.blue_.ptr<float>(j);
    for (int i = 0; i < geo.nx; ++i) {
      const std::uint16_t* p = sum + i * geo.fxi * ch;
      if (colour) {
        int bb = 0, gg = 0, rr = 0;
        for (int q = 0; q < geo.fxi; ++q) {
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
        for (int q = 0; q < geo.fxi; ++q) v += p[q];
        g[i] = static_cast<float>(v) * inv_area;
        b[i] = 0.0f;
      }
    }
  }
  for (int j = 0; j < geo.ny; ++j) {
    const float* up = ws.grey_.ptr<float>(std::max(j - 1, 0));
    const float* mid = ws.grey_.ptr<float>(j);
    const float* down = ws.grey_.ptr<float>(std::min(j + 1, geo.ny - 1));
    float* t = ws.texture_.ptr<float>(j);
    for (int i = 0; i < geo.nx; ++i) {
      const int il = std::max(i - 1, 0), ir = std::min(i + 1, geo.nx - 1);
      t[i] = 0.5f * (std::abs(mid[ir] - mid[il]) + std::abs(down[i] - up[i]));
    }
  }
  // Coarse grid: 2x2 fine cells.
  const int cnx = geo.nx / 2, cny = geo.ny / 2;
  ws.coarse_grey_.create(cny, cnx, CV_32F);
  ws.coarse_blue_.create(cny, cnx, CV_32F);
  ws.coarse_texture_.create(cny, cnx, CV_32F);
  for (int j = 0; j < cny; ++j) {
    const float* t0 = ws.texture_.ptr<float>(2 * j);
    const float* t1 = ws.texture_.ptr<float>(2 * j + 1);
    float* ct = ws.coarse_texture_.ptr<float>(j);
    const float* g0 = ws.grey_.ptr<float>(2 * j);
    const float* g1 = ws.grey_.ptr<float>(2 * j + 1);
    const float* b0 = ws.blue_.ptr<float>(2 * j);
    const float* b1 = ws.blue_.ptr<float>(2 * j + 1);
    float* cg = ws.coarse_grey_.ptr<float>(j);
    float* cb = ws.coarse_blue_.ptr<float>(j);
    for (int i = 0; i < cnx; ++i) {
      cg[i] = 0.25f * (g0[2 * i] + g0[2 * i + 1] + g1[2 * i] + g1[2 * i + 1]);
      cb[i] = 0.25f * (b0[2 * i] + b0[2 * i + 1] + b1[2 * i] + b1[2 * i + 1]);
      ct[i] = 0.25f * (t0[2 * i] + t0[2 * i + 1] + t1[2 * i] + t1[2 * i + 1]);
    }
  }
}

struct Hough {
  int n_phi = 0, n_rho = 0;
  double phi0_deg = 0.0;   // angle of bin 0
  double rho_max = 0.0;    // rho of bin 0 is -rho_max
};

/// Every coarse cell with a gradient votes for the lines through it within +-kHoughSpread degrees
/// of the edge orientation, weighted by gradient and radial weight; grey and blueness both vote.
void houghVote(const Geometry& geo, const Radial& radial, const SkylineParams& params, const Hough& h,
               SkylineWorkspace& ws) {
  ws.hough_.assign(static_cast<std::size_t>(h.n_phi) * h.n_rho, 0.0f);
  const int cnx = ws.coarse_grey_.cols, cny = ws.coarse_grey_.rows;
  const double thr = params.min_gradient;
  for (const cv::Mat* chan : {&ws.coarse_grey_, &ws.coarse_blue_, &ws.coarse_texture_}) {
    for (int j = 1; j + 1 < cny; ++j) {
      const float* up = chan->ptr<float>(j - 1);
      const float* mid = chan->ptr<float>(j);
      const float* down = chan->ptr<float>(j + 1);
      const double y = 0.5 * (geo.fineY(2.0 * j) + geo.fineY(2.0 * j + 1.0)) - geo.centre.y;
      for (int i = 1; i + 1 < cnx; ++i) {
        // Sobel / 8: a step of d grey levels between neighbouring cells gives |g| = d.
        const double gx = 0.125 * ((up[i + 1] + 2 * mid[i + 1] + down[i + 1]) - (up[i - 1] + 2 * mid[i - 1] + down[i - 1]));
        const double gy = 0.125 * ((down[i - 1] + 2 * down[i] + down[i + 1]) - (up[i - 1] + 2 * up[i] + up[i + 1]));
        const double m = std::hypot(gx, gy);
        if (m < thr) continue;
        const double x = 0.5 * (geo.fineX(2.0 * i) + geo.fineX(2.0 * i + 1.0)) - geo.centre.x;
        const double w = radial(x, y);
        if (w <= 0.0) continue;
        // Line normal along the gradient, oriented downward.
        const double phi_deg = std::atan2(gy >= 0 ? gx : -gx, std::abs(gy)) * kDegPerRad;
        const int centre_bin = static_cast<int>(std::lround(phi_deg - h.phi0_deg));
        const float vote = static_cast<float>(m * w);
        for (int k = std::max(0, centre_bin - kHoughSpread); k <= std::min(h.n_phi - 1, centre_bin + kHoughSpread); ++k) {
          const double rho = x * ws.sin_[k] + y * ws.cos_[k];
          const int rb = static_cast<int>(std::lround((rho + h.rho_max) / kHoughRhoPx));
          if (rb >= 0 && rb < h.n_rho) ws.hough_[static_cast<std::size_t>(k) * h.n_rho + rb] += vote;
        }
      }
    }
  }
}

/// Side statistics of a line on the coarse grid: mean grey, blueness, texture, spread.
struct Sides {
  double n_a = 0, n_b = 0;
  double g_a = 0, g_b = 0, b_a = 0, b_b = 0, t_a = 0, t_b = 0;
  double var_ga = 0, var_gb = 0, var_ba = 0, var_bb = 0;
};

Sides sideStats(const Geometry& geo, const Radial& radial, const Line& line, const SkylineWorkspace& ws) {
  Sides s;
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const int cnx = ws.coarse_grey_.cols, cny = ws.coarse_grey_.rows;
  double sg_a = 0, sg_b = 0, sb_a = 0, sb_b = 0, qg_a = 0, qg_b = 0, qb_a = 0, qb_b = 0, st_a = 0, st_b = 0;
  for (int j = 0; j < cny; ++j) {
    const double y = 0.5 * (geo.fineY(2.0 * j) + geo.fineY(2.0 * j + 1.0)) - geo.centre.y;
    const float* g = ws.coarse_grey_.ptr<float>(j);
    const float* b = ws.coarse_blue_.ptr<float>(j);
    const float* t0 = ws.texture_.ptr<float>(2 * j);
    const float* t1 = ws.texture_.ptr<float>(2 * j + 1);
    for (int i = 0; i < cnx; ++i) {
      const double x = 0.5 * (geo.fineX(2.0 * i) + geo.fineX(2.0 * i + 1.0)) - geo.centre.x;
      const double d = x * sp + y * cp - line.rho;
      const double ad = std::abs(d);
      if (ad < kGapPx || ad > kBandPx) continue;
      const double w = radial(x, y);
      if (w <= 0.0) continue;
      const double t = 0.25 * (t0[2 * i] + t0[2 * i + 1] + t1[2 * i] + t1[2 * i + 1]);
      if (d < 0) {
        s.n_a += w;
        sg_a += w * g[i];
        qg_a += w * g[i] * g[i];
        sb_a += w * b[i];
        qb_a += w * b[i] * b[i];
        st_a += w * t;
      } else {
        s.n_b += w;
        sg_b += w * g[i];
        qg_b += w * g[i] * g[i];
        sb_b += w * b[i];
        qb_b += w * b[i] * b[i];
        st_b += w * t;
      }
    }
  }
  if (s.n_a > 0) {
    s.g_a = sg_a / s.n_a;
    s.b_a = sb_a / s.n_a;
    s.t_a = st_a / s.n_a;
    s.var_ga = std::max(0.0, qg_a / s.n_a - s.g_a * s.g_a);
    s.var_ba = std::max(0.0, qb_a / s.n_a - s.b_a * s.b_a);
  }
  if (s.n_b > 0) {
    s.g_b = sg_b / s.n_b;
    s.b_b = sb_b / s.n_b;
    s.t_b = st_b / s.n_b;
    s.var_gb = std::max(0.0, qg_b / s.n_b - s.g_b * s.g_b);
    s.var_bb = std::max(0.0, qb_b / s.n_b - s.b_b * s.b_b);
  }
  return s;
}

/// Fractions of smooth coarse cells (texture under half the mean texture below the line and under
/// `max_sky_texture`): in the part of the support circle farthest above the line (within
/// kFarStripPx of its top: the sky, even when an island or a treeline stands on the horizon),
/// and in the whole part below it.
void smoothFractions(const Geometry& geo, const Radial& radial, const Line& line, const SkylineWorkspace& ws,
                     double max_sky_texture, double& above, double& below, double& mean_below) {
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const cv::Mat& tex = ws.coarse_texture_;
  double n_b = 0.0, s_b = 0.0;
  const double far_limit = -(radial.r_zero + line.rho) + kFarStripPx;
  for (int pass = 0; pass < 2; ++pass) {
    const double thr = std::min(max_sky_texture, 0.5 * mean_below);
    double n_a = 0.0, sm_a = 0.0, sm_b = 0.0;
    for (int j = 0; j < tex.rows; ++j) {
      const double y = 0.5 * (geo.fineY(2.0 * j) + geo.fineY(2.0 * j + 1.0)) - geo.centre.y;
      const float* t = tex.ptr<float>(j);
      for (int i = 0; i < tex.cols; ++i) {
        const double x = 0.5 * (geo.fineX(2.0 * i) + geo.fineX(2.0 * i + 1.0)) - geo.centre.x;
        const double d = x * sp + y * cp - line.rho;
        if (std::abs(d) < kGapPx) continue;
        const double w = radial(x, y);
        if (w <= 0.0) continue;
        if (pass == 0) {
          if (d > 0) {
            n_b += w;
            s_b += w * t[i];
          }
        } else if (d < 0) {
          if (d > far_limit) continue;
          n_a += w;
          if (t[i] < thr) sm_a += w;
        } else if (t[i] < thr) {
          sm_b += w;
        }
      }
    }
    if (pass == 0) {
      mean_below = n_b > 0 ? s_b / n_b : 0.0;
    } else {
      above = n_a > 0 ? sm_a / n_a : 0.0;
      below = n_b > 0 ? sm_b / n_b : 0.0;
    }
  }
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

double residual(const cv::Point2d& p, const Line& l, const cv::Point2d& c) {
  return (p.x - c.x) * std::sin(l.phi) + (p.y - c.y) * std::cos(l.phi) - l.rho;
}

/// Tukey-biweight IRLS of a line to points with strengths, starting from `line`.
Line tukeyFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& strength, const cv::Point2d& centre,
              double scale_px, Line line, std::vector<double>& w, int iterations) {
  w.resize(pts.size());
  for (int it = 0; it < iterations; ++it) {
    for (std::size_t k = 0; k < pts.size(); ++k) {
      const double u = residual(pts[k], line, centre) / scale_px;
      w[k] = std::abs(u) < 1.0 ? strength[k] * (1.0 - u * u) * (1.0 - u * u) : 0.0;
    }
    Line next;
    if (!fitLine(pts, w, centre, next)) break;
    line = next;
  }
  return line;
}

/// Edge points along `line` on the fine grid: at every 4 px along the chord of the support circle,
/// the strongest step within +-band_px of the projection of (grey, blueness) on the line's own
/// local contrast (means 4-20 px either side), oriented so that the side above is positive: the
/// polarity of an edge is its own (a treeline is darker than the sky above and the water below).
/// Returns the number of positions searched; `contrast` gets the local step of the projection.
int fineEdgePoints(const Geometry& geo, const Radial& radial, const Line& line, double band_px, double min_step,
                   bool colour, SkylineWorkspace& ws, double& wg, double& wb, double& wt, double& contrast,
                   double& separation) {
  ws.points_.clear();
  ws.strengths_.clear();
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = radial.halfChord(line.rho);
  const int band = static_cast<int>(std::ceil(band_px / kCellPx));
  const int side = std::max(band + 2, 5);  // profile s = -side .. side cells
  const int n_profile = 2 * side + 1;
  const double foot_x = geo.centre.x + line.rho * sp, foot_y = geo.centre.y + line.rho * cp;
  ws.profiles_.clear();
  ws.foot_.clear();
  double sum_ga = 0, sum_gb = 0, sum_ba = 0, sum_bb = 0, sum_ta = 0, sum_tb = 0, n = 0;
  for (double t = -std::floor(half / kCellPx) * kCellPx; t <= half; t += kCellPx) {
    const double px = foot_x + t * cp, py = foot_y - t * sp;
    const double wr = radial(px - geo.centre.x, py - geo.centre.y);
    if (wr <= 0.0) continue;
    // Profile inside the grid, else the position is not counted.
    const double s_end = side * kCellPx;
    const double i0 = geo.toFineI(px - s_end * sp), j0 = geo.toFineJ(py - s_end * cp);
    const double i1 = geo.toFineI(px + s_end * sp), j1 = geo.toFineJ(py + s_end * cp);
    if (std::min(i0, i1) < 0.0 || std::max(i0, i1) > geo.nx - 1.0 || std::min(j0, j1) < 0.0 ||
        std::max(j0, j1) > geo.ny - 1.0) {
      continue;
    }
    ws.foot_.push_back({px, py, wr});
    for (int k = 0; k < n_profile; ++k) {
      const double s = (k - side) * kCellPx;
      const double fi = geo.toFineI(px + s * sp), fj = geo.toFineJ(py + s * cp);
      const float g = sampleBilinear(ws.grey_, fi, fj), b = colour ? sampleBilinear(ws.blue_, fi, fj) : 0.0f;
      const float tx = sampleBilinear(ws.texture_, fi, fj);
      ws.profiles_.push_back(g);
      ws.profiles_.push_back(b);
      ws.profiles_.push_back(tx);
      if (k - side >= 1 && k - side <= 5) {
        sum_gb += wr * g;
        sum_bb += wr * b;
        sum_tb += wr * tx;
        n += wr;
      } else if (side - k >= 1 && side - k <= 5) {
        sum_ga += wr * g;
        sum_ba += wr * b;
        sum_ta += wr * tx;
      }
    }
  }
  const int samples = static_cast<int>(ws.foot_.size());
  contrast = 0.0;
  separation = 0.0;
  if (n <= 0.0) return samples;
  const double dg = (sum_ga - sum_gb) / n, db = (sum_ba - sum_bb) / n, dt = (sum_ta - sum_tb) / n;
  contrast = std::sqrt(dg * dg + db * db + dt * dt);
  if (contrast < 1e-6) return samples;
  wg = dg / contrast;
  wb = db / contrast;
  wt = dt / contrast;
  std::array<float, 64> prof{}, step{};
  if (n_profile > static_cast<int>(prof.size())) return samples;
  double var_sum = 0.0, var_n = 0.0;
  const double mean_a = wg * sum_ga / n + wb * sum_ba / n + wt * sum_ta / n;
  const double mean_b = wg * sum_gb / n + wb * sum_bb / n + wt * sum_tb / n;
  for (int q = 0; q < samples; ++q) {
    const float* pr = ws.profiles_.data() + static_cast<std::size_t>(q) * n_profile * 3;
    for (int k = 0; k < n_profile; ++k) {
      prof[k] = static_cast<float>(wg * pr[3 * k] + wb * pr[3 * k + 1] + wt * pr[3 * k + 2]);
      const int d = k - side;
      if (d >= 1 && d <= 5) {
        var_sum += ws.foot_[q].z * (prof[k] - mean_b) * (prof[k] - mean_b);
        var_n += ws.foot_[q].z;
      } else if (d <= -1 && d >= -5) {
        var_sum += ws.foot_[q].z * (prof[k] - mean_a) * (prof[k] - mean_a);
        var_n += ws.foot_[q].z;
      }
    }
    // Step between samples k-1 and k, two either side; the side above positive.
    int best_k = -1;
    float best = 0.0f;
    for (int k = 2; k + 1 < n_profile; ++k) {
      step[k] = 0.5f * ((prof[k - 1] + prof[k - 2]) - (prof[k] + prof[k + 1]));
      if (k >= 3 && k + 2 < n_profile && std::abs(k - side) <= band && step[k] > best) {
        best = step[k];
        best_k = k;
      }
    }
    if (best_k < 0 || best < min_step) continue;
    const double a = step[best_k - 1], b = step[best_k], c = step[best_k + 1];
    const double denom = a - 2.0 * b + c;
    const double delta = denom < 0.0 ? std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) : 0.0;
    const double s_edge = (best_k - side - 0.5 + delta) * kCellPx;
    const cv::Point3d& f = ws.foot_[q];
    ws.points_.emplace_back(f.x + s_edge * sp, f.y + s_edge * cp);
    ws.strengths_.push_back(best * f.z);
  }
  separation = contrast / std::sqrt(var_sum / std::max(var_n, 1e-9) + 1.0);
  return samples;
}

/// Bilinear sample of the projection coef . (B, G, R) (or of grey) of the input at input (x, y).
double sampleInput(const cv::Mat& img, double x, double y, const std::array<double, 3>& coef) {
  x = std::clamp(x, 0.0, img.cols - 1.001);
  y = std::clamp(y, 0.0, img.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const double fx = x - x0, fy = y - y0;
  const double w00 = (1 - fx) * (1 - fy), w01 = fx * (1 - fy), w10 = (1 - fx) * fy, w11 = fx * fy;
  const std::uint8_t* r0 = img.ptr<std::uint8_t>(y0);
  const std::uint8_t* r1 = img.ptr<std::uint8_t>(y0 + 1);
  if (img.channels() == 1) return coef[0] * (w00 * r0[x0] + w01 * r0[x0 + 1] + w10 * r1[x0] + w11 * r1[x0 + 1]);
  double v = 0.0;
  for (int c = 0; c < 3; ++c) {
    v += coef[c] * (w00 * r0[3 * x0 + c] + w01 * r0[3 * x0 + 3 + c] + w10 * r1[3 * x0 + c] + w11 * r1[3 * x0 + 3 + c]);
  }
  return v;
}

/// Sub-pixel edge points along `line` on the full-resolution input: every 4 px along the chord,
/// the maximum of the projection's derivative across the line within +-band_px (1-px samples,
/// each the mean of two taps along the line, parabola through the peak). Returns positions searched.
int fullEdgePoints(const cv::Mat& img, const Geometry& geo, const Radial& radial, const Line& line,
                   const std::array<double, 3>& coef, double band_px, double min_step, SkylineWorkspace& ws) {
  ws.points_.clear();
  ws.strengths_.clear();
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = radial.halfChord(line.rho);
  const int band = static_cast<int>(std::ceil(band_px));
  const int side = band + 2;
  const int n_profile = 2 * side + 1;
  std::array<double, 64> prof{}, der{};
  if (n_profile > static_cast<int>(prof.size())) return 0;
  const double frame_rows = img.rows * geo.rs;
  const double foot_x = geo.centre.x + line.rho * sp, foot_y = geo.centre.y + line.rho * cp;
  int samples = 0;
  for (double t = -std::floor(half / kCellPx) * kCellPx; t <= half; t += kCellPx) {
    const double px = foot_x + t * cp, py = foot_y - t * sp;
    const double wr = radial(px - geo.centre.x, py - geo.centre.y);
    if (wr <= 0.0) continue;
    const double ex = side * sp + 1.0, ey = side * cp + 1.0;
    if (px - std::abs(ex) < 0.0 || px + std::abs(ex) > img.cols - 1.0 || py - std::abs(ey) < 0.0 ||
        py + std::abs(ey) > frame_rows - 1.0) {
      continue;
    }
    ++samples;
    for (int k = 0; k < n_profile; ++k) {
      const double s = k - side;
      const double x = px + s * sp, y = py + s * cp;
      prof[k] = 0.5 * (sampleInput(img, x - 0.5 * cp, geo.toInputY(y + 0.5 * sp), coef) +
                       sampleInput(img, x + 0.5 * cp, geo.toInputY(y - 0.5 * sp), coef));
    }
    int best_k = -1;
    double best = 0.0;
    for (int k = 1; k + 1 < n_profile; ++k) {
      der[k] = prof[k - 1] - prof[k + 1];  // above minus below, over 2 px
      if (k >= 2 && k + 2 < n_profile && std::abs(k - side) <= band && der[k] > best) {
        best = der[k];
        best_k = k;
      }
    }
    if (best_k < 0 || best < min_step) continue;
    const double a = der[best_k - 1], b = der[best_k], c = der[best_k + 1];
    const double denom = a - 2.0 * b + c;
    const double delta = denom < 0.0 ? std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) : 0.0;
    const double s_edge = best_k - side + delta;
    ws.points_.emplace_back(px + s_edge * sp, py + s_edge * cp);
    ws.strengths_.push_back(best * wr);
  }
  return samples;
}

/// Tukey IRLS with its scale from the residuals (MAD), never below `min_scale_px`.
Line adaptiveTukeyFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& strength,
                      const cv::Point2d& centre, double min_scale_px, Line line, std::vector<double>& w,
                      std::vector<double>& tmp, double& scale_px) {
  scale_px = min_scale_px;
  for (int it = 0; it < 6; ++it) {
    tmp.clear();
    for (const cv::Point2d& p : pts) tmp.push_back(std::abs(residual(p, line, centre)));
    if (tmp.empty()) break;
    std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
    scale_px = std::max(min_scale_px, 4.685 * 1.4826 * tmp[tmp.size() / 2]);
    line = tukeyFit(pts, strength, centre, scale_px, line, w, 1);
  }
  return line;
}

}  // namespace

SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& ws) {
  SkylineResult res;
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return res;
  Geometry geo;
  geo.rs = std::max(1, params.row_scale);
  geo.row_offset = params.row_offset_px;
  geo.fxi = kCellPx;
  geo.fyi = std::max(1, kCellPx / geo.rs);
  geo.nx = image.cols / geo.fxi;
  geo.ny = image.rows / geo.fyi;
  if (geo.nx < 16 || geo.ny < 16) return res;
  const int frame_rows = image.rows * geo.rs;
  geo.centre = {0.5 * (image.cols - 1), 0.5 * (frame_rows - 1)};
  const bool colour = image.channels() == 3;

  Radial radial;
  radial.r_zero = params.support_radius_px > 0.0 ? params.support_radius_px
                                                 : 0.5 * std::min(image.cols, frame_rows) + 10.0;
  radial.r_full = std::max(0.0, radial.r_zero - params.support_taper_px);

  buildFineGrid(image, geo, ws);

  // Hough accumulator over (phi, rho).
  Hough h;
  const int max_deg = static_cast<int>(std::ceil(params.max_roll_deg));
  h.phi0_deg = -max_deg;
  h.n_phi = 2 * max_deg + 1;
  h.rho_max = radial.r_zero;
  h.n_rho = static_cast<int>(2.0 * h.rho_max / kHoughRhoPx) + 1;
  if (static_cast<int>(ws.sin_.size()) != h.n_phi) {
    ws.sin_.resize(h.n_phi);
    ws.cos_.resize(h.n_phi);
  }
  for (int k = 0; k < h.n_phi; ++k) {
    ws.sin_[k] = static_cast<float>(std::sin((h.phi0_deg + k) / kDegPerRad));
    ws.cos_[k] = static_cast<float>(std::cos((h.phi0_deg + k) / kDegPerRad));
  }
  houghVote(geo, radial, params, h, ws);

  // Peaks: greedy maxima, suppressing +-4 degrees and +-16 px around each.
  ws.candidates_.clear();
  for (int c = 0; c < params.max_candidates; ++c) {
    std::size_t best = 0;
    float best_v = 0.0f;
    for (std::size_t q = 0; q < ws.hough_.size(); ++q) {
      if (ws.hough_[q] > best_v) {
        best_v = ws.hough_[q];
        best = q;
      }
    }
    if (best_v <= 0.0f) break;
    const int k = static_cast<int>(best / h.n_rho), rb = static_cast<int>(best % h.n_rho);
    SkylineCandidate cand;
    cand.roll_deg = h.phi0_deg + k;
    cand.offset_px = rb * kHoughRhoPx - h.rho_max;
    cand.votes = best_v;
    ws.candidates_.push_back(cand);
    for (int kk = std::max(0, k - 4); kk <= std::min(h.n_phi - 1, k + 4); ++kk) {
      for (int r = std::max(0, rb - 4); r <= std::min(h.n_rho - 1, rb + 4); ++r) {
        ws.hough_[static_cast<std::size_t>(kk) * h.n_rho + r] = 0.0f;
      }
    }
  }
  res.candidates = static_cast<int>(ws.candidates_.size());
  if (ws.candidates_.empty()) {
    res.status = SkylineStatus::no_split;
    return res;
  }

  // Judge each candidate: refine it on the fine grid, then score its straightness over the whole
  // support chord and how much its upper side looks like sky.
  int best_c = -1;
  Line best_line;
  double best_wg = 1.0, best_wb = 0.0, best_wt = 0.0;
  Sides best_sides;
  for (std::size_t c = 0; c < ws.candidates_.size(); ++c) {
    SkylineCandidate& cand = ws.candidates_[c];
    Line line{cand.roll_deg / kDegPerRad, cand.offset_px};
    double wg = 1.0, wb = 0.0, wt = 0.0, contrast = 0.0, separation = 0.0;
    int samples = 0;
    for (double band : {12.0, 6.0}) {
      samples = fineEdgePoints(geo, radial, line, band, params.min_step, colour, ws, wg, wb, wt, contrast, separation);
      if (ws.points_.size() < 4) break;
      line = tukeyFit(ws.points_, ws.strengths_, geo.centre, 2.0 * band, line, ws.weights_, 4);
    }
    samples = fineEdgePoints(geo, radial, line, 6.0, params.min_step, colour, ws, wg, wb, wt, contrast, separation);
    int inl = 0;
    double sq = 0.0;
    std::vector<double>& st = ws.weights_;
    st.clear();
    for (std::size_t q = 0; q < ws.points_.size(); ++q) {
      const double r = residual(ws.points_[q], line, geo.centre);
      if (std::abs(r) < 4.0) {
        ++inl;
        sq += r * r;
        st.push_back(ws.strengths_[q]);
      }
    }
    const Sides sides = sideStats(geo, radial, line, ws);
    cand.roll_deg = line.phi * kDegPerRad;
    cand.offset_px = line.rho;
    cand.coverage = samples > 0 ? static_cast<double>(inl) / samples : 0.0;
    cand.rms_px = inl > 0 ? std::sqrt(sq / inl) : 0.0;
    cand.step = contrast;
    cand.separation = separation;
    cand.sky_texture = sides.t_a;
    cand.ground_texture = sides.t_b;
    cand.sky_grey = sides.g_a;
    cand.ground_grey = sides.g_b;
    cand.sky_blue = sides.b_a;
    cand.ground_blue = sides.b_b;
    // Sky cues: brighter, bluer, smoother above. Each counts, none is required (dusk skies are
    // orange, night skies darker than sand, an island's shore has the island above it).
    double cues = 0.0, n_cues = 0.0;
    cues += std::clamp((sides.g_a - sides.g_b) / 20.0, 0.0, 1.0);
    n_cues += 1.0;
    if (colour) {
      cues += std::clamp((sides.b_a - sides.b_b) / 20.0, 0.0, 1.0);
      n_cues += 1.0;
    }
    cues += sides.t_b > 0.0 ? std::clamp((sides.t_b - sides.t_a) / sides.t_b * 2.0, 0.0, 1.0) : 0.0;
    n_cues += 1.0;
    const double sky = cues / n_cues;
    cand.score = cand.coverage * cand.coverage * cand.coverage * (0.25 + sky) * std::min(cand.separation, 4.0);
    if (best_c < 0 || cand.score > ws.candidates_[best_c].score) {
      best_c = static_cast<int>(c);
      best_line = line;
      best_wg = wg;
      best_wb = wb;
      best_wt = wt;
      best_sides = sides;
    }
  }
  const SkylineCandidate& win = ws.candidates_[best_c];

  // Final fit on the full-resolution image, in the winner's own projection.
  Line line = best_line;
  std::array<double, 3> coef{};
  (void)best_wt;
  if (colour) {
    coef = {0.114 * best_wg + best_wb, 0.587 * best_wg, 0.299 * best_wg - best_wb};
  } else {
    coef = {best_wg >= 0.0 ? 1.0 : -1.0, 0.0, 0.0};
  }
  double scale_px = params.inlier_tolerance_px;
  // A boundary seen in texture only (grey sky over a field as bright) has no step to locate on
  // the full-resolution image: its fine-grid fit stands.
  const double colour_part = std::hypot(best_wg, best_wb);
  const Line fine_line = line;
  for (int pass = 0; pass < 2 && colour_part > 0.7; ++pass) {
    res.samples = fullEdgePoints(image, geo, radial, line, coef, pass == 0 ? 6.0 : 4.0, 0.5 * params.min_step, ws);
    if (ws.points_.size() < 4) break;
    line = adaptiveTukeyFit(ws.points_, ws.strengths_, geo.centre, params.inlier_tolerance_px, line, ws.weights_,
                            ws.residuals_, scale_px);
  }
  // The sub-pixel fit refines the line; if it wandered off to another edge, the fine fit stands.
  if (std::abs(line.phi - fine_line.phi) * kDegPerRad > 2.0 || std::abs(line.rho - fine_line.rho) > 6.0) {
    line = fine_line;
  }
  res.edge_points = static_cast<int>(ws.points_.size());
  {
    double sq = 0.0;
    int inl = 0;
    for (const cv::Point2d& p : ws.points_) {
      const double r = residual(p, line, geo.centre);
      if (std::abs(r) < scale_px) {
        ++inl;
        sq += r * r;
      }
    }
    res.inliers = inl;
    res.rms_px = inl > 0 ? std::sqrt(sq / inl) : 0.0;
  }
  res.roll_deg = line.phi * kDegPerRad;
  res.horizon_offset_px = line.rho;
  res.coverage = win.coverage;
  res.separation = win.separation;
  res.sky_mean_grey = best_sides.g_a;
  res.ground_mean_grey = best_sides.g_b;
  res.sky_texture = best_sides.t_a;
  res.ground_texture = best_sides.t_b;
  double mean_below = 0.0;
  smoothFractions(geo, radial, line, ws, params.max_sky_texture, res.sky_smooth_fraction, res.ground_smooth_fraction,
                  mean_below);

  const double coverage_score = std::clamp((res.coverage - 0.3) / 0.5, 0.0, 1.0);
  const double contrast_score = std::clamp((res.separation - 1.0) / 2.0, 0.0, 1.0);
  res.confidence = coverage_score * contrast_score;
  if (std::max(res.sky_mean_grey, res.ground_mean_grey) < params.dark_level) {
    res.status = SkylineStatus::dark;
  } else if (res.coverage < params.min_coverage) {
    res.status = SkylineStatus::weak_edge;
  } else if (res.separation < params.min_separation) {
    res.status = SkylineStatus::low_contrast;
  } else if (res.sky_smooth_fraction < params.min_sky_smooth_fraction ||
             res.sky_smooth_fraction < res.ground_smooth_fraction + params.min_smooth_margin) {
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
