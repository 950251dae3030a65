// Edge points along a candidate line: on the fine feature grid in the line's own local contrast
// (to refine and judge candidates), and to sub-pixel on the full-resolution input (the final fit).
#include "vision/skyline_edges.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>

#include <opencv2/core/hal/intrin.hpp>

namespace monoalt::vision::skyline_detail {

namespace {

constexpr double kStridePx = 8.0;  // candidate edge search, positions along the line
// The full-resolution edge search runs down input columns for lines within 41 degrees of level
// (steeper ones: along the normal, interpolated; at 45 degrees the column search was 0.7 degree off
// on the grey known-line scene).
constexpr double kColumnProfileCos = 0.75;

/// Bilinear sample of a 4-channel float grid (grey, blueness, log texture, 0): one vector per
/// corner, the same operations per channel as a scalar sample, so the same values.
inline void sampleBilinear4(const cv::Mat& m, double x, double y, float* out) {
  x = std::clamp(x, 0.0, m.cols - 1.001);
  y = std::clamp(y, 0.0, m.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const float* r0 = m.ptr<float>(y0) + 4 * x0;
  const float* r1 = m.ptr<float>(y0 + 1) + 4 * x0;
#if CV_SIMD128
  const cv::v_float32x4 vfx = cv::v_setall_f32(fx), vfy = cv::v_setall_f32(fy);
  const cv::v_float32x4 a = cv::v_load(r0), b = cv::v_load(r0 + 4), c = cv::v_load(r1), d = cv::v_load(r1 + 4);
  const cv::v_float32x4 top = a + vfx * (b - a), bottom = c + vfx * (d - c);
  cv::v_store(out, top + vfy * (bottom - top));
#else
  for (int c = 0; c < 4; ++c) {
    const float top = r0[c] + fx * (r0[4 + c] - r0[c]);
    const float bottom = r1[c] + fx * (r1[4 + c] - r1[c]);
    out[c] = top + fy * (bottom - top);
  }
#endif
}

/// A profile's strongest step: its sample, strength and sub-sample offset.
template <typename T>
struct ProfileStep {
  int k = -1;
  T strength = 0;
  double offset = 0.0;
};

/// The strongest positive step d[k] for k in [lo, hi] (the first of equals) if it is at least
/// `min_step`, with the vertex of the parabola through it and its two neighbours as a sub-sample
/// offset in [-0.5, 0.5] (0 where the three do not make a peak).
template <typename T>
std::optional<ProfileStep<T>> strongestStep(const std::array<T, 64>& d, int lo, int hi, double min_step) {
  ProfileStep<T> e;
  for (int k = lo; k <= hi; ++k) {
    if (d[k] > e.strength) {
      e.strength = d[k];
      e.k = k;
    }
  }
  if (e.k < 0 || e.strength < min_step) return std::nullopt;
  const double a = d[e.k - 1], b = d[e.k], c = d[e.k + 1];
  const double denom = a - 2.0 * b + c;
  e.offset = denom < 0.0 ? std::clamp(0.5 * (a - c) / denom, -0.5, 0.5) : 0.0;
  return e;
}

/// Weighted sums of the fine features over the cells 1-5 either side of a line (a = above).
struct SideSums {
  double ga = 0, gb = 0, ba = 0, bb = 0, ta = 0, tb = 0, n = 0;
};

/// The feature profiles across `line` (samples -side .. side cells of kCellPx) at every kStridePx
/// along the chord where the profile lies inside the grid: their feet and radial weights in
/// ws.foot_, the samples in ws.profiles_; returns the sums of the local side means.
SideSums sampleProfiles(const Geometry& geo, const Radial& radial, const Line& line, int side, SkylineWorkspace& ws) {
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = radial.halfChord(line.rho);
  const int n_profile = 2 * side + 1;
  const double foot_x = geo.centre.x + line.rho * sp, foot_y = geo.centre.y + line.rho * cp;
  ws.foot_.clear();
  const std::size_t max_positions = static_cast<std::size_t>(2.0 * half / kStridePx) + 2;
  ws.profiles_.resize(max_positions * n_profile * 4);
  float* prof_out = ws.profiles_.data();
  SideSums sum;
  for (double t = -std::floor(half / kStridePx) * kStridePx; t <= half; t += kStridePx) {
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
    if (ws.foot_.size() >= max_positions) break;
    ws.foot_.push_back({px, py, wr});
    // Grid coordinates are affine in s: start and step instead of a division per sample.
    const double fi0 = geo.toFineI(px - side * kCellPx * sp), fj0 = geo.toFineJ(py - side * kCellPx * cp);
    const double dfi = geo.toFineI(px + kCellPx * sp) - geo.toFineI(px),
                 dfj = geo.toFineJ(py + kCellPx * cp) - geo.toFineJ(py);
    float* const pr = prof_out;
    // Blueness is 0 throughout a grey image's grid.
    for (int k = 0; k < n_profile; ++k, prof_out += 4)
      sampleBilinear4(ws.features_, fi0 + k * dfi, fj0 + k * dfj, prof_out);
    // Local side means over 1-5 cells either side.
    for (int k = side + 1; k <= side + 5; ++k) {
      sum.gb += wr * pr[4 * k];
      sum.bb += wr * pr[4 * k + 1];
      sum.tb += wr * pr[4 * k + 2];
      sum.n += wr;
    }
    for (int k = side - 5; k <= side - 1; ++k) {
      sum.ga += wr * pr[4 * k];
      sum.ba += wr * pr[4 * k + 1];
      sum.ta += wr * pr[4 * k + 2];
    }
  }
  return sum;
}

}  // namespace

int fineEdgePoints(const Geometry& geo, const Radial& radial, const Line& line, double band_px, double min_step,
                   SkylineWorkspace& ws, LocalEdge& le) {
  ws.points_.clear();
  ws.strengths_.clear();
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const int band = static_cast<int>(std::ceil(band_px / kCellPx));
  const int side = std::max(band + 2, 5);  // profile s = -side .. side cells
  const int n_profile = 2 * side + 1;
  const SideSums sum = sampleProfiles(geo, radial, line, side, ws);
  const int samples = static_cast<int>(ws.foot_.size());
  le.contrast = 0.0;
  le.separation = 0.0;
  const double n = sum.n;
  if (n <= 0.0) return samples;
  const double dg = (sum.ga - sum.gb) / n, db = (sum.ba - sum.bb) / n, dt = (sum.ta - sum.tb) / n;
  le.g_a = sum.ga / n;
  le.g_b = sum.gb / n;
  le.b_a = sum.ba / n;
  le.b_b = sum.bb / n;
  le.t_a = sum.ta / n;
  le.t_b = sum.tb / n;
  le.contrast = std::sqrt(dg * dg + db * db + dt * dt);
  if (le.contrast < 1e-6) return samples;
  const double wg = le.wg = dg / le.contrast;
  const double wb = le.wb = db / le.contrast;
  const double wt = le.wt = dt / le.contrast;
  std::array<float, 64> prof{}, step{};
  if (n_profile > static_cast<int>(prof.size())) return samples;
  double var_sum = 0.0, var_n = 0.0;
  const double mean_a = wg * sum.ga / n + wb * sum.ba / n + wt * sum.ta / n;
  const double mean_b = wg * sum.gb / n + wb * sum.bb / n + wt * sum.tb / n;
  for (int q = 0; q < samples; ++q) {
    const float* pr = ws.profiles_.data() + static_cast<std::size_t>(q) * n_profile * 4;
    for (int k = 0; k < n_profile; ++k) {
      prof[k] = static_cast<float>(wg * pr[4 * k] + wb * pr[4 * k + 1] + wt * pr[4 * k + 2]);
    }
    const double z = ws.foot_[q].z;
    for (int k = side - 5; k <= side - 1; ++k) {
      var_sum += z * (prof[k] - mean_a) * (prof[k] - mean_a);
      var_n += z;
    }
    for (int k = side + 1; k <= side + 5; ++k) {
      var_sum += z * (prof[k] - mean_b) * (prof[k] - mean_b);
      var_n += z;
    }
    // Step between samples k-1 and k, two either side; the side above positive.
    for (int k = 2; k + 1 < n_profile; ++k) step[k] = 0.5f * ((prof[k - 1] + prof[k - 2]) - (prof[k] + prof[k + 1]));
    const auto e = strongestStep(step, std::max(3, side - band), std::min(n_profile - 3, side + band), min_step);
    if (!e) continue;
    const double s_edge = (e->k - side - 0.5 + e->offset) * kCellPx;
    const cv::Point3d& f = ws.foot_[q];
    ws.points_.emplace_back(f.x + s_edge * sp, f.y + s_edge * cp);
    ws.strengths_.push_back(e->strength * f.z);
  }
  le.separation = le.contrast / std::sqrt(var_sum / std::max(var_n, 1e-9) + 1.0);
  return samples;
}

namespace {

/// Bilinear sample of the projection coef . (B, G, R) (or of grey) of the input at input (x, y).
inline float sampleInput(const cv::Mat& img, double x, double y, const std::array<float, 3>& coef) {
  x = std::clamp(x, 0.0, img.cols - 1.001);
  y = std::clamp(y, 0.0, img.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const std::uint8_t* r0 = img.ptr<std::uint8_t>(y0);
  const std::uint8_t* r1 = r0 + img.step[0];
  if (img.channels() == 1) {
    const float top = r0[x0] + fx * (r0[x0 + 1] - r0[x0]), bottom = r1[x0] + fx * (r1[x0 + 1] - r1[x0]);
    return coef[0] * (top + fy * (bottom - top));
  }
  float v = 0.0f;
  const int i = 3 * x0;
#if CV_SIMD128
  // Eight bytes a row hold both pixels (B, G, R and one more lane, unused), unless that reads
  // past the row.
  if (x0 + 3 < img.cols) {
    const auto load = [](const std::uint8_t* p, cv::v_float32x4& left, cv::v_float32x4& right) {
      const cv::v_uint16x8 px = cv::v_load_expand(p);
      cv::v_uint32x4 lo, unused;
      cv::v_expand(px, lo, unused);
      left = cv::v_cvt_f32(cv::v_reinterpret_as_s32(lo));
      cv::v_expand(cv::v_rotate_right<3>(px), lo, unused);
      right = cv::v_cvt_f32(cv::v_reinterpret_as_s32(lo));
    };
    const cv::v_float32x4 vfx = cv::v_setall_f32(fx), vfy = cv::v_setall_f32(fy);
    cv::v_float32x4 a, b, c, d;
    load(r0 + i, a, b);
    load(r1 + i, c, d);
    const cv::v_float32x4 top = a + vfx * (b - a), bottom = c + vfx * (d - c);
    const cv::v_float32x4 prod = cv::v_float32x4(coef[0], coef[1], coef[2], 0.0f) * (top + vfy * (bottom - top));
    float lanes[4];
    cv::v_store(lanes, prod);
    v += lanes[0];
    v += lanes[1];
    v += lanes[2];
    return v;
  }
#endif
  for (int c = 0; c < 3; ++c) {
    const float top = r0[i + c] + fx * (r0[i + 3 + c] - r0[i + c]);
    const float bottom = r1[i + c] + fx * (r1[i + 3 + c] - r1[i + c]);
    v += coef[c] * (top + fy * (bottom - top));
  }
  return v;
}

/// Projection coef . (B, G, R) (or coef[0] x grey) of input pixel (x, row).
inline float pixelValue(const std::uint8_t* row, int x, int channels, const std::array<float, 3>& coef) {
  if (channels == 1) return coef[0] * static_cast<float>(row[x]);
  const std::uint8_t* p = row + 3 * x;
  return coef[0] * static_cast<float>(p[0]) + coef[1] * static_cast<float>(p[1]) + coef[2] * static_cast<float>(p[2]);
}

/// fullEdgePoints for a line near level (cos phi >= kColumnProfileCos): the profile is the input column
/// through each position (pixels as they are, no interpolation), the edge's row on it found to
/// sub-pixel by the parabola, the band widened to the same distance from the line.
int fullEdgeColumns(const cv::Mat& img, const Geometry& geo, const Radial& radial, const Line& line,
                    const std::array<float, 3>& coef, double band_px, double stride_px, double min_step,
                    SkylineWorkspace& ws) {
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = radial.halfChord(line.rho);
  // Frame px along the column per px from the line is 1 / cp; input rows per frame px 1 / rs.
  const int band = static_cast<int>(std::ceil(band_px / (cp * geo.rs)));
  const int side = band + 2;
  const int n_profile = 2 * side + 1;
  std::array<float, 64> prof{}, der{};
  if (n_profile > static_cast<int>(prof.size())) return 0;
  const int channels = img.channels();
  const double foot_x = geo.centre.x + line.rho * sp;
  int samples = 0;
  for (double t = -std::floor(half / stride_px) * stride_px; t <= half; t += stride_px) {
    const int x = static_cast<int>(std::lround(foot_x + t * cp));
    if (x < 0 || x >= img.cols) continue;
    // The line's row at column x, frame then input rows.
    const double y_line = geo.centre.y + (line.rho - (x - geo.centre.x) * sp) / cp;
    const double wr = radial(x - geo.centre.x, y_line - geo.centre.y);
    if (wr <= 0.0) continue;
    const int r0 = static_cast<int>(std::lround(geo.toInputY(y_line))) - side;
    if (r0 < 0 || r0 + n_profile > img.rows) continue;
    ++samples;
    const std::uint8_t* row = img.ptr<std::uint8_t>(r0);
    for (int k = 0; k < n_profile; ++k, row += img.step[0]) prof[k] = pixelValue(row, x, channels, coef);
    for (int k = 1; k + 1 < n_profile; ++k) der[k] = prof[k - 1] - prof[k + 1];  // above minus below, 2 rows
    const auto e = strongestStep(der, std::max(2, side - band), std::min(n_profile - 3, side + band), min_step);
    if (!e) continue;
    const double y_edge = (r0 + e->k + e->offset) * geo.rs + geo.row_offset;
    ws.points_.emplace_back(static_cast<double>(x), y_edge);
    ws.strengths_.push_back(e->strength * wr);
  }
  return samples;
}

}  // namespace

/// Near level, down the input columns (fullEdgeColumns); steeper, along the normal, interpolated.
int fullEdgePoints(const cv::Mat& img, const Geometry& geo, const Radial& radial, const Line& line,
                   const std::array<float, 3>& coef, double band_px, double stride_px, double min_step,
                   SkylineWorkspace& ws) {
  ws.points_.clear();
  ws.strengths_.clear();
  const double sp = std::sin(line.phi), cp = std::cos(line.phi);
  const double half = radial.halfChord(line.rho);
  const int band = static_cast<int>(std::ceil(band_px));
  const int side = band + 2;
  const int n_profile = 2 * side + 1;
  std::array<double, 64> prof{}, der{};
  if (n_profile > static_cast<int>(prof.size())) return 0;
  if (cp >= kColumnProfileCos) return fullEdgeColumns(img, geo, radial, line, coef, band_px, stride_px, min_step, ws);
  const double frame_rows = img.rows * geo.rs;
  const double foot_x = geo.centre.x + line.rho * sp, foot_y = geo.centre.y + line.rho * cp;
  int samples = 0;
  for (double t = -std::floor(half / stride_px) * stride_px; t <= half; t += stride_px) {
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
      prof[k] = sampleInput(img, x, geo.toInputY(y), coef);
    }
    for (int k = 1; k + 1 < n_profile; ++k) der[k] = prof[k - 1] - prof[k + 1];  // above minus below, over 2 px
    const auto e = strongestStep(der, std::max(2, side - band), std::min(n_profile - 3, side + band), min_step);
    if (!e) continue;
    const double s_edge = e->k - side + e->offset;
    ws.points_.emplace_back(px + s_edge * sp, py + s_edge * cp);
    ws.strengths_.push_back(e->strength * wr);
  }
  return samples;
}

}  // namespace monoalt::vision::skyline_detail
