// The skyline detector's feature grids: 4-px cell means of grey, blueness and texture, their 8-px
// coarse grid, the interleaved features sampled along lines, and the table of weighted cells.
#include "vision/skyline_grid.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include <opencv2/core/hal/hal.hpp>
#include <opencv2/core/hal/intrin.hpp>

#include "vision/skyline_kernels.hpp"

namespace monoalt::vision::skyline_detail {

namespace {

// Texture enters edge search and votes as kTextureGain * log(1 + texture): a smooth sky over a
// field as bright as it differs by a factor in texture, not by a difference.
constexpr float kTextureGain = 20.0f;

/// Grey and blueness (B - R) averaged over the fine cells.
void fineMeans(const cv::Mat& image, const Geometry& geo, SkylineWorkspace& ws) {
  static_assert(kCellPx == 4, "the cell sums add 4 pixels");
  const int ch = image.channels();
  const bool colour = ch == 3;
  ws.grey_.create(geo.ny, geo.nx, CV_32F);
  ws.blue_.create(geo.ny, geo.nx, CV_32F);
  // Per fine row, the channel sums of each cell (exact integers) in planes of nx.
  ws.sums_.create(1, ch * geo.nx, CV_32S);
  std::uint32_t* sums = reinterpret_cast<std::uint32_t*>(ws.sums_.ptr<std::int32_t>(0));
  const float inv_area = 1.0f / static_cast<float>(kCellPx * geo.fyi);
  for (int j = 0; j < geo.ny; ++j) {
    cellSums(image.ptr<std::uint8_t>(j * geo.fyi), image.step[0], geo.fyi, ch, geo.nx, sums);
    const std::uint32_t* sb = sums;
    const std::uint32_t* sg = colour ? sums + geo.nx : sums;
    const std::uint32_t* sr = colour ? sums + 2 * geo.nx : sums;
    float* g = ws.grey_.ptr<float>(j);
    float* b = ws.blue_.ptr<float>(j);
    int i = 0;
#if CV_SIMD128
    const cv::v_float32x4 va = cv::v_setall_f32(inv_area);
    const auto load = [](const std::uint32_t* p) { return cv::v_cvt_f32(cv::v_reinterpret_as_s32(cv::v_load(p))); };
    if (colour) {
      const cv::v_float32x4 kb = cv::v_setall_f32(0.114f), kg = cv::v_setall_f32(0.587f), kr = cv::v_setall_f32(0.299f);
      for (; i + 4 <= geo.nx; i += 4) {
        const cv::v_float32x4 fb = load(sb + i) * va, fg = load(sg + i) * va, fr = load(sr + i) * va;
        cv::v_store(g + i, kb * fb + kg * fg + kr * fr);
        cv::v_store(b + i, fb - fr);
      }
    } else {
      const cv::v_float32x4 zero = cv::v_setzero_f32();
      for (; i + 4 <= geo.nx; i += 4) {
        cv::v_store(g + i, load(sb + i) * va);
        cv::v_store(b + i, zero);
      }
    }
#endif
    for (; i < geo.nx; ++i) {
      if (colour) {
        const float fb = static_cast<float>(sb[i]) * inv_area, fg = static_cast<float>(sg[i]) * inv_area;
        const float fr = static_cast<float>(sr[i]) * inv_area;
        g[i] = 0.114f * fb + 0.587f * fg + 0.299f * fr;
        b[i] = fb - fr;
      } else {
        g[i] = static_cast<float>(sb[i]) * inv_area;
        b[i] = 0.0f;
      }
    }
  }
}

/// Texture of the fine cells (mean |gradient|), and texture + 1 in log_texture_ (its log later).
void fineTexture(const Geometry& geo, SkylineWorkspace& ws) {
  ws.texture_.create(geo.ny, geo.nx, CV_32F);
  ws.log_texture_.create(geo.ny, geo.nx, CV_32F);
  for (int j = 0; j < geo.ny; ++j) {
    const float* up = ws.grey_.ptr<float>(std::max(j - 1, 0));
    const float* mid = ws.grey_.ptr<float>(j);
    const float* down = ws.grey_.ptr<float>(std::min(j + 1, geo.ny - 1));
    float* t = ws.texture_.ptr<float>(j);
    float* t1 = ws.log_texture_.ptr<float>(j);
    // The smaller difference on each axis: texture has both neighbours differ, a single step
    // edge only one, so edges neither look textured nor shift texture boundaries.
    const auto cellTexture = [&](int i) {
      const int il = std::max(i - 1, 0), ir = std::min(i + 1, geo.nx - 1);
      const float c = mid[i];
      t[i] =
          std::min(std::abs(mid[ir] - c), std::abs(c - mid[il])) + std::min(std::abs(down[i] - c), std::abs(c - up[i]));
      t1[i] = t[i] + 1.0f;
    };
    cellTexture(0);
    textureRow(up, mid, down, 1, geo.nx - 1, t, t1);
    cellTexture(geo.nx - 1);
  }
}

/// Coarse grid: grey, blueness and texture averaged over 2x2 fine cells, and the log texture
/// (OpenCV's vectorised log, the one cv::log calls) that votes.
void coarseGrid(const Geometry& geo, SkylineWorkspace& ws) {
  const int cnx = geo.nx / 2, cny = geo.ny / 2;
  ws.coarse_grey_.create(cny, cnx, CV_32F);
  ws.coarse_blue_.create(cny, cnx, CV_32F);
  ws.coarse_texture_.create(cny, cnx, CV_32F);
  ws.coarse_log_texture_.create(cny, cnx, CV_32F);
  for (int j = 0; j < cny; ++j) {
    const float* t0 = ws.texture_.ptr<float>(2 * j);
    const float* t1 = ws.texture_.ptr<float>(2 * j + 1);
    float* ct = ws.coarse_texture_.ptr<float>(j);
    float* clt = ws.coarse_log_texture_.ptr<float>(j);
    const float* g0 = ws.grey_.ptr<float>(2 * j);
    const float* g1 = ws.grey_.ptr<float>(2 * j + 1);
    const float* b0 = ws.blue_.ptr<float>(2 * j);
    const float* b1 = ws.blue_.ptr<float>(2 * j + 1);
    float* cg = ws.coarse_grey_.ptr<float>(j);
    float* cb = ws.coarse_blue_.ptr<float>(j);
    int i = 0;
#if CV_SIMD128
    // Even and odd fine cells deinterleaved, summed in the scalar loop's order.
    const cv::v_float32x4 quarter = cv::v_setall_f32(0.25f), one = cv::v_setall_f32(1.0f);
    for (; i + 4 <= cnx; i += 4) {
      cv::v_float32x4 e0, o0, e1, o1;
      cv::v_load_deinterleave(g0 + 2 * i, e0, o0);
      cv::v_load_deinterleave(g1 + 2 * i, e1, o1);
      cv::v_store(cg + i, quarter * (e0 + o0 + e1 + o1));
      cv::v_load_deinterleave(b0 + 2 * i, e0, o0);
      cv::v_load_deinterleave(b1 + 2 * i, e1, o1);
      cv::v_store(cb + i, quarter * (e0 + o0 + e1 + o1));
      cv::v_load_deinterleave(t0 + 2 * i, e0, o0);
      cv::v_load_deinterleave(t1 + 2 * i, e1, o1);
      const cv::v_float32x4 t = quarter * (e0 + o0 + e1 + o1);
      cv::v_store(ct + i, t);
      cv::v_store(clt + i, one + t);
    }
#endif
    for (; i < cnx; ++i) {
      cg[i] = 0.25f * (g0[2 * i] + g0[2 * i + 1] + g1[2 * i] + g1[2 * i + 1]);
      cb[i] = 0.25f * (b0[2 * i] + b0[2 * i + 1] + b1[2 * i] + b1[2 * i + 1]);
      ct[i] = 0.25f * (t0[2 * i] + t0[2 * i + 1] + t1[2 * i] + t1[2 * i + 1]);
      clt[i] = 1.0f + ct[i];
    }
  }
  float* clt = ws.coarse_log_texture_.ptr<float>(0);
  const int n = cnx * cny;
  cv::hal::log32f(clt, clt, n);
  for (int k = 0; k < n; ++k) clt[k] *= kTextureGain;
}

}  // namespace

void buildFeatureGrid(const cv::Mat& image, const Geometry& geo, SkylineWorkspace& ws) {
  fineMeans(image, geo, ws);
  fineTexture(geo, ws);
  coarseGrid(geo, ws);
  // Interleaved (grey, blueness, log texture, 0) for sampling along lines, a vector per cell.
  const int n_fine = geo.nx * geo.ny;
  float* lt = ws.log_texture_.ptr<float>(0);
  cv::hal::log32f(lt, lt, n_fine);
  ws.features_.create(geo.ny, geo.nx, CV_32FC4);
  interleaveFeatures(ws.grey_.ptr<float>(0), ws.blue_.ptr<float>(0), lt, n_fine, kTextureGain,
                     ws.features_.ptr<float>(0));
}

void prepareCoarseGeometry(const Geometry& geo, const Radial& radial, int max_deg, SkylineWorkspace& ws) {
  const int cnx = geo.nx / 2, cny = geo.ny / 2;
  const std::array<double, 10> key{static_cast<double>(cnx),
                                   static_cast<double>(cny),
                                   static_cast<double>(geo.rs),
                                   static_cast<double>(geo.fyi),
                                   geo.row_offset,
                                   geo.centre.x,
                                   geo.centre.y,
                                   radial.r_full,
                                   radial.r_zero,
                                   static_cast<double>(max_deg)};
  if (key == ws.geometry_key_ && !ws.cell_rows_.empty()) return;
  ws.geometry_key_ = key;
  ws.coarse_x_.resize(cnx);
  ws.coarse_y_.resize(cny);
  ws.coarse_w_.resize(static_cast<std::size_t>(cnx) * cny);
  for (int i = 0; i < cnx; ++i) {
    ws.coarse_x_[i] = static_cast<float>(0.5 * (geo.fineX(2.0 * i) + geo.fineX(2.0 * i + 1.0)) - geo.centre.x);
  }
  ws.cells_.clear();
  ws.cell_rows_.clear();
  ws.cell_index_.clear();
  for (int j = 0; j < cny; ++j) {
    ws.cell_rows_.push_back(static_cast<int>(ws.cells_.size()));
    const float y = static_cast<float>(0.5 * (geo.fineY(2.0 * j) + geo.fineY(2.0 * j + 1.0)) - geo.centre.y);
    ws.coarse_y_[j] = y;
    for (int i = 0; i < cnx; ++i) {
      const float x = ws.coarse_x_[i];
      const float w = static_cast<float>(radial(x, y));
      ws.coarse_w_[static_cast<std::size_t>(j) * cnx + i] = w;
      if (w <= 0.0f) continue;
      ws.cells_.push_back({x, y, w, 0.0f, 0.0f, 0.0f});
      ws.cell_index_.push_back(j * cnx + i);
    }
  }
  ws.cell_rows_.push_back(static_cast<int>(ws.cells_.size()));
  const int n_phi = 2 * max_deg + 1;
  ws.sin_.resize(n_phi);
  ws.cos_.resize(n_phi);
  for (int k = 0; k < n_phi; ++k) {
    ws.sin_[k] = static_cast<float>(std::sin((-max_deg + k) / kDegPerRad));
    ws.cos_[k] = static_cast<float>(std::cos((-max_deg + k) / kDegPerRad));
  }
  ws.hough_xs_.resize(static_cast<std::size_t>(cnx) * n_phi);
  for (int i = 0; i < cnx; ++i) {
    for (int k = 0; k < n_phi; ++k)
      ws.hough_xs_[static_cast<std::size_t>(i) * n_phi + k] = ws.coarse_x_[i] * ws.sin_[k];
  }
}

void buildCellTable(SkylineWorkspace& ws) {
  const float* g = ws.coarse_grey_.ptr<float>(0);
  const float* b = ws.coarse_blue_.ptr<float>(0);
  const float* t = ws.coarse_texture_.ptr<float>(0);
  for (std::size_t n = 0; n < ws.cells_.size(); ++n) {
    const int idx = ws.cell_index_[n];
    ws.cells_[n].g = g[idx];
    ws.cells_[n].b = b[idx];
    ws.cells_[n].t = t[idx];
  }
}

}  // namespace monoalt::vision::skyline_detail
