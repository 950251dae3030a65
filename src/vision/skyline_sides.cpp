// Statistics of the regions either side of a candidate line: weighted means and spreads over the
// coarse cell table within bands of the line, and the fractions of smooth (sky-like) cells.
#include "vision/skyline_sides.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <span>

namespace monoalt::vision::skyline_detail {

namespace {

constexpr double kBandPx = 64.0;  // side statistics within this distance of the line
constexpr double kNearPx = 32.0;  // ground test: the band just below a line (beyond kGapPx)

/// Cells [first, last) of the cell table.
struct IndexRange {
  int first, last;
};

/// Index ranges into cells_ that hold every cell of `row` whose signed distance
/// c.x * sp + c.y * cp - rho may lie in one of `intervals` (widened by a cell, so rounding never
/// drops one), sorted and merged: visiting them visits the cells that can count in the order of
/// the whole table, so sums over them equal the sums over the whole table exactly.
int rowRanges(const SkylineWorkspace& ws, int row, float sp, float cp, float rho,
              std::span<const std::array<float, 2>> intervals, std::array<IndexRange, 4>& out) {
  const int first = ws.cell_rows_[row], last = ws.cell_rows_[row + 1];
  if (first >= last) return 0;
  const SkylineCell& c0 = ws.cells_[first];
  const float d0 = c0.x * sp + c0.y * cp - rho;
  const float dk = static_cast<float>(2 * kCellPx) * sp;  // change of d per cell along the row
  const int n = last - first;
  int m = 0;
  for (const std::array<float, 2>& iv : intervals) {
    const float lo = iv[0] - 1.0f, hi = iv[1] + 1.0f;
    int k0 = 0, k1 = n;
    if (std::abs(dk) < 1e-3f) {
      if (d0 < lo - 1.0f || d0 > hi + 1.0f) continue;
    } else {
      float a = (lo - d0) / dk, b = (hi - d0) / dk;
      if (a > b) std::swap(a, b);
      if (b < -1.0f || a > static_cast<float>(n) + 1.0f) continue;
      k0 = std::max(0, static_cast<int>(std::floor(std::max(a, -2.0f))) - 1);
      k1 = std::min(n, static_cast<int>(std::ceil(std::min(b, static_cast<float>(n) + 2.0f))) + 2);
    }
    if (k0 >= k1) continue;
    out[m++] = {first + k0, first + k1};
  }
  for (int q = 1; q < m; ++q) {  // insertion sort of at most 3
    for (int r = q; r > 0 && out[r].first < out[r - 1].first; --r) std::swap(out[r], out[r - 1]);
  }
  int merged = 0;
  for (int q = 0; q < m; ++q) {
    if (merged > 0 && out[q].first <= out[merged - 1].last) {
      out[merged - 1].last = std::max(out[merged - 1].last, out[q].last);
    } else {
      out[merged++] = out[q];
    }
  }
  return merged;
}

}  // namespace

Sides sideStats(const Radial& radial, const Line& line, const SkylineWorkspace& ws) {
  Sides s;
  const float sp = static_cast<float>(std::sin(line.phi)), cp = static_cast<float>(std::cos(line.phi));
  const float rho = static_cast<float>(line.rho);
  const float far_limit = static_cast<float>(-(radial.r_zero + line.rho) + kFarStripPx);
  double sg_a = 0, sg_b = 0, sb_a = 0, sb_b = 0, qg_a = 0, qg_b = 0, qb_a = 0, qb_b = 0, st_a = 0, st_b = 0;
  double n_near = 0, st_near = 0, n_far = 0, st_far = 0;
  // Only cells in the far strip or within the bands either side count.
  constexpr float kInf = 1e30f;
  const std::array<std::array<float, 2>, 3> intervals{{{-kInf, std::min(far_limit, -static_cast<float>(kGapPx))},
                                                       {-static_cast<float>(kBandPx), -static_cast<float>(kGapPx)},
                                                       {static_cast<float>(kGapPx), static_cast<float>(kBandPx)}}};
  const auto add = [&](const SkylineCell& c) {
    const float d = c.x * sp + c.y * cp - rho;
    if (d < -static_cast<float>(kGapPx) && d <= far_limit) {
      n_far += c.w;
      st_far += c.w * c.t;
    } else if (d > static_cast<float>(kGapPx) && d < static_cast<float>(kNearPx)) {
      n_near += c.w;
      st_near += c.w * c.t;
    }
    const float ad = std::abs(d);
    if (ad < static_cast<float>(kGapPx) || ad > static_cast<float>(kBandPx)) return;
    const double w = c.w;
    if (d < 0) {
      s.n_a += w;
      sg_a += w * c.g;
      qg_a += w * c.g * c.g;
      sb_a += w * c.b;
      qb_a += w * c.b * c.b;
      st_a += w * c.t;
    } else {
      s.n_b += w;
      sg_b += w * c.g;
      qg_b += w * c.g * c.g;
      sb_b += w * c.b;
      qb_b += w * c.b * c.b;
      st_b += w * c.t;
    }
  };
  std::array<IndexRange, 4> ranges{};
  for (int row = 0; row + 1 < static_cast<int>(ws.cell_rows_.size()); ++row) {
    const int n_ranges = rowRanges(ws, row, sp, cp, rho, intervals, ranges);
    for (int q = 0; q < n_ranges; ++q) {
      for (int ci = ranges[q].first; ci < ranges[q].last; ++ci) add(ws.cells_[ci]);
    }
  }
  s.t_near_b = n_near > 0 ? st_near / n_near : 0.0;
  s.t_far = n_far > 0 ? st_far / n_far : 0.0;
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

SmoothFractions smoothFractions(const Radial& radial, const Line& line, const SkylineWorkspace& ws,
                                double max_sky_texture) {
  const float sp = static_cast<float>(std::sin(line.phi)), cp = static_cast<float>(std::cos(line.phi));
  const float rho = static_cast<float>(line.rho), gap = static_cast<float>(kGapPx);
  const float far_limit = static_cast<float>(-(radial.r_zero + line.rho) + kFarStripPx);
  double n_b = 0.0, s_b = 0.0;
  for (const SkylineCell& c : ws.cells_) {
    const float d = c.x * sp + c.y * cp - rho;
    if (d > gap) {
      n_b += c.w;
      s_b += c.w * c.t;
    }
  }
  const double mean_below = n_b > 0 ? s_b / n_b : 0.0;
  const float thr = static_cast<float>(std::min(max_sky_texture, 0.5 * mean_below));
  double n_a = 0.0, sm_a = 0.0, sm_b = 0.0, g_a = 0.0;
  for (const SkylineCell& c : ws.cells_) {
    const float d = c.x * sp + c.y * cp - rho;
    if (d < -gap && d <= far_limit) {
      n_a += c.w;
      g_a += c.w * c.g;
      if (c.t < thr) sm_a += c.w;
    } else if (d > gap && c.t < thr) {
      sm_b += c.w;
    }
  }
  SmoothFractions f;
  f.above = n_a > 0 ? sm_a / n_a : 0.0;
  f.below = n_b > 0 ? sm_b / n_b : 0.0;
  f.far_grey = n_a > 0 ? g_a / n_a : 0.0;
  return f;
}

}  // namespace monoalt::vision::skyline_detail
