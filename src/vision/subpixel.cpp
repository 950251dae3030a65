// Sub-pixel fits on the SAD surface and an inverse-compositional Lucas-Kanade refinement.
#include "monoalt/vision/subpixel.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

namespace monoalt::vision {

double equiangularOffset(double s_m, double s_0, double s_p) {
  const double slope = std::max(s_m, s_p) - s_0;
  if (!(slope > 0.0)) return 0.0;
  return std::clamp((s_m - s_p) / (2.0 * slope), -0.5, 0.5);
}

double parabolaOffset(double s_m, double s_0, double s_p) {
  const double curvature = s_m - 2.0 * s_0 + s_p;
  if (!(curvature > 0.0)) return 0.0;
  return std::clamp((s_m - s_p) / (2.0 * curvature), -0.5, 0.5);
}

namespace {

inline int pixel(const cv::Mat& img, int x, int y) {
  x = std::clamp(x, 0, img.cols - 1);
  y = std::clamp(y, 0, img.rows - 1);
  return img.at<std::uint8_t>(y, x);
}

/// Sums over the block of G_x * P and G_y * P, with P the previous image's block-sized area whose
/// top-left corner is (ox, oy) (pixels beyond the image replicated from its edge). Integers:
/// exact, so the summation order (and the compiler's vectorisation of it) cannot change them.
struct Correlation {
  std::int64_t x = 0, y = 0;
};

Correlation correlate(const std::int16_t* gx, const std::int16_t* gy, int bs, const cv::Mat& previous, int ox,
                      int oy) {
  Correlation c;
  if (ox >= 0 && oy >= 0 && ox + bs <= previous.cols && oy + bs <= previous.rows) {
    for (int y = 0; y < bs; ++y) {
      const std::uint8_t* row = previous.ptr<std::uint8_t>(oy + y) + ox;
      const std::int16_t* g_x = gx + static_cast<std::ptrdiff_t>(y) * bs;
      const std::int16_t* g_y = gy + static_cast<std::ptrdiff_t>(y) * bs;
      // 16-bit products summed in pairs into 32 bits: the form compilers turn into PMADDWD.
      std::array<std::int16_t, 256> r;  // block_size <= 256 (checked by the caller)
      for (int x = 0; x < bs; ++x) r[static_cast<std::size_t>(x)] = static_cast<std::int16_t>(row[x]);
      std::int32_t sx = 0, sy = 0;  // |G| <= 255: a row of up to 256 pixels fits easily
      for (int x = 0; x < bs; ++x) {
        sx += g_x[x] * r[static_cast<std::size_t>(x)];
        sy += g_y[x] * r[static_cast<std::size_t>(x)];
      }
      c.x += sx;
      c.y += sy;
    }
    return c;
  }
  for (int y = 0; y < bs; ++y) {
    for (int x = 0; x < bs; ++x) {
      const std::int64_t v = pixel(previous, ox + x, oy + y);
      c.x += gx[static_cast<std::ptrdiff_t>(y) * bs + x] * v;
      c.y += gy[static_cast<std::ptrdiff_t>(y) * bs + x] * v;
    }
  }
  return c;
}

}  // namespace

bool refineLucasKanade(const cv::Mat& current, const cv::Mat& previous, int block_x, int block_y, int block_size,
                       double& dx, double& dy, const LucasKanadeParams& params) {
  // Inverse compositional: the template (the current block) and its gradient g are fixed, so the
  // 2x2 Hessian is computed once. The step needs b = sum g (I(x + p) - T(x)) with I the bilinear
  // interpolation of the previous image: I(x + p) = sum_kl w_kl P(x + q + (k, l)) with q the
  // integer part of p and w_kl its weights, so b = sum_kl w_kl C_kl - sum g T, where C_kl is the
  // correlation of g with the previous image at the integer offset q + (k, l). The iterations stay
  // within a pixel or two of the start, so a handful of integer correlations (cached) serve them
  // all instead of one bilinear resampling of the block per iteration. Gradients are central
  // differences G = 2 g of the 8-bit images: every sum but the final combination is exact.
  const int bs = block_size;
  if (bs < 1 || bs > 256) return false;
  const std::size_t n = static_cast<std::size_t>(bs) * static_cast<std::size_t>(bs);
  thread_local std::vector<std::int16_t> gx, gy;
  gx.resize(n);
  gy.resize(n);
  std::int64_t hxx = 0, hxy = 0, hyy = 0, tx = 0, ty = 0;
  const bool block_inside =
      block_x >= 1 && block_y >= 1 && block_x + bs < current.cols && block_y + bs < current.rows;
  for (int y = 0; y < bs; ++y) {
    const int cy = block_y + y;
    std::int16_t* g_x = &gx[static_cast<std::size_t>(y * bs)];
    std::int16_t* g_y = &gy[static_cast<std::size_t>(y * bs)];
    std::array<std::int16_t, 256> t;  // the template row
    if (block_inside) {
      const std::uint8_t* up = current.ptr<std::uint8_t>(cy - 1) + block_x;
      const std::uint8_t* mid = current.ptr<std::uint8_t>(cy) + block_x;
      const std::uint8_t* dn = current.ptr<std::uint8_t>(cy + 1) + block_x;
      for (int x = 0; x < bs; ++x) {
        t[static_cast<std::size_t>(x)] = static_cast<std::int16_t>(mid[x]);
        g_x[x] = static_cast<std::int16_t>(mid[x + 1] - mid[x - 1]);
        g_y[x] = static_cast<std::int16_t>(dn[x] - up[x]);
      }
    } else {
      for (int x = 0; x < bs; ++x) {
        const int cx = block_x + x;
        t[static_cast<std::size_t>(x)] = static_cast<std::int16_t>(pixel(current, cx, cy));
        g_x[x] = static_cast<std::int16_t>(pixel(current, cx + 1, cy) - pixel(current, cx - 1, cy));
        g_y[x] = static_cast<std::int16_t>(pixel(current, cx, cy + 1) - pixel(current, cx, cy - 1));
      }
    }
    // 16-bit products summed into 32 bits per row (PMADDWD), exact.
    std::int32_t row_xx = 0, row_xy = 0, row_yy = 0, row_tx = 0, row_ty = 0;
    for (int x = 0; x < bs; ++x) {
      const auto tx_ = static_cast<std::size_t>(x);
      row_xx += g_x[x] * g_x[x];
      row_xy += g_x[x] * g_y[x];
      row_yy += g_y[x] * g_y[x];
      row_tx += g_x[x] * t[tx_];
      row_ty += g_y[x] * t[tx_];
    }
    hxx += row_xx;
    hxy += row_xy;
    hyy += row_yy;
    tx += row_tx;
    ty += row_ty;
  }
  // g = G / 2: the Hessian of g is that of G over 4, b that of G over 2.
  const double h_xx = 0.25 * static_cast<double>(hxx);
  const double h_xy = 0.25 * static_cast<double>(hxy);
  const double h_yy = 0.25 * static_cast<double>(hyy);
  const double det = h_xx * h_yy - h_xy * h_xy;
  if (!(det > 1e-6 * (h_xx + h_yy) * (h_xx + h_yy)) || det <= 0.0) return false;

  // Correlations cached on a small grid of integer offsets around the start.
  constexpr int kCache = 6;
  const int cache_x0 = static_cast<int>(std::floor(block_x + dx)) - kCache / 2 + 1;
  const int cache_y0 = static_cast<int>(std::floor(block_y + dy)) - kCache / 2 + 1;
  std::array<Correlation, kCache * kCache> cache{};
  std::array<bool, kCache * kCache> cached{};
  auto correlationAt = [&](int ox, int oy) {
    const int cx = ox - cache_x0;
    const int cy = oy - cache_y0;
    if (cx < 0 || cy < 0 || cx >= kCache || cy >= kCache) return correlate(gx.data(), gy.data(), bs, previous, ox, oy);
    const auto i = static_cast<std::size_t>(cy * kCache + cx);
    if (!cached[i]) {
      cache[i] = correlate(gx.data(), gy.data(), bs, previous, ox, oy);
      cached[i] = true;
    }
    return cache[i];
  };

  const double start_x = dx;
  const double start_y = dy;
  double px = dx, py = dy;
  for (int it = 0; it < params.max_iterations; ++it) {
    const double sx = block_x + px;
    const double sy = block_y + py;
    const int ix = static_cast<int>(std::floor(sx));
    const int iy = static_cast<int>(std::floor(sy));
    const double fx = sx - ix;
    const double fy = sy - iy;
    const Correlation c00 = correlationAt(ix, iy), c10 = correlationAt(ix + 1, iy);
    const Correlation c01 = correlationAt(ix, iy + 1), c11 = correlationAt(ix + 1, iy + 1);
    const double w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
    const double bx = 0.5 * (w00 * static_cast<double>(c00.x) + w10 * static_cast<double>(c10.x) +
                             w01 * static_cast<double>(c01.x) + w11 * static_cast<double>(c11.x) -
                             static_cast<double>(tx));
    const double by = 0.5 * (w00 * static_cast<double>(c00.y) + w10 * static_cast<double>(c10.y) +
                             w01 * static_cast<double>(c01.y) + w11 * static_cast<double>(c11.y) -
                             static_cast<double>(ty));
    const double step_x = (h_yy * bx - h_xy * by) / det;
    const double step_y = (h_xx * by - h_xy * bx) / det;
    px -= step_x;
    py -= step_y;
    if (std::abs(px - start_x) > params.max_step_px || std::abs(py - start_y) > params.max_step_px) return false;
    if (std::abs(step_x) < params.tolerance_px && std::abs(step_y) < params.tolerance_px) break;
  }
  dx = px;
  dy = py;
  return true;
}

}  // namespace monoalt::vision
