// Sub-pixel fits on the SAD surface and an inverse-compositional Lucas-Kanade refinement.
#include "monoalt/vision/subpixel.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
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

inline float pixel(const cv::Mat& img, int x, int y) {
  x = std::clamp(x, 0, img.cols - 1);
  y = std::clamp(y, 0, img.rows - 1);
  return img.at<std::uint8_t>(y, x);
}

}  // namespace

bool refineLucasKanade(const cv::Mat& current, const cv::Mat& previous, int block_x, int block_y, int block_size,
                       double& dx, double& dy, const LucasKanadeParams& params) {
  // Inverse compositional: the template (the current block) and its gradient are fixed, so the
  // 2x2 Hessian is computed once; each iteration only resamples the previous image.
  const int n = block_size * block_size;
  thread_local std::vector<float> tmpl, gx, gy;
  tmpl.resize(static_cast<std::size_t>(n));
  gx.resize(static_cast<std::size_t>(n));
  gy.resize(static_cast<std::size_t>(n));
  double hxx = 0, hxy = 0, hyy = 0;
  const bool block_inside = block_x >= 1 && block_y >= 1 && block_x + block_size < current.cols &&
                            block_y + block_size < current.rows;
  for (int y = 0; y < block_size; ++y) {
    const int cy = block_y + y;
    float row_xx = 0, row_xy = 0, row_yy = 0;  // per row in float, then summed in double
    auto* t = &tmpl[static_cast<std::size_t>(y * block_size)];
    auto* g_x = &gx[static_cast<std::size_t>(y * block_size)];
    auto* g_y = &gy[static_cast<std::size_t>(y * block_size)];
    if (block_inside) {
      const std::uint8_t* up = current.ptr<std::uint8_t>(cy - 1) + block_x;
      const std::uint8_t* mid = current.ptr<std::uint8_t>(cy) + block_x;
      const std::uint8_t* dn = current.ptr<std::uint8_t>(cy + 1) + block_x;
      for (int x = 0; x < block_size; ++x) {
        t[x] = mid[x];
        g_x[x] = 0.5f * static_cast<float>(mid[x + 1] - mid[x - 1]);
        g_y[x] = 0.5f * static_cast<float>(dn[x] - up[x]);
      }
    } else {
      for (int x = 0; x < block_size; ++x) {
        const int cx = block_x + x;
        t[x] = pixel(current, cx, cy);
        g_x[x] = 0.5f * (pixel(current, cx + 1, cy) - pixel(current, cx - 1, cy));
        g_y[x] = 0.5f * (pixel(current, cx, cy + 1) - pixel(current, cx, cy - 1));
      }
    }
    for (int x = 0; x < block_size; ++x) {
      row_xx += g_x[x] * g_x[x];
      row_xy += g_x[x] * g_y[x];
      row_yy += g_y[x] * g_y[x];
    }
    hxx += row_xx;
    hxy += row_xy;
    hyy += row_yy;
  }
  const double det = hxx * hyy - hxy * hxy;
  if (!(det > 1e-6 * (hxx + hyy) * (hxx + hyy)) || det <= 0.0) return false;
  const double start_x = dx;
  const double start_y = dy;
  double px = dx, py = dy;
  for (int it = 0; it < params.max_iterations; ++it) {
    const double sx = block_x + px;
    const double sy = block_y + py;
    const int ix = static_cast<int>(std::floor(sx));
    const int iy = static_cast<int>(std::floor(sy));
    const float fx = static_cast<float>(sx - ix);
    const float fy = static_cast<float>(sy - iy);
    const float w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
    double bx = 0, by = 0;
    const bool inside = ix >= 0 && iy >= 0 && ix + block_size < previous.cols && iy + block_size < previous.rows;
    for (int y = 0; y < block_size; ++y) {
      const auto* g_x = &gx[static_cast<std::size_t>(y * block_size)];
      const auto* g_y = &gy[static_cast<std::size_t>(y * block_size)];
      const auto* t = &tmpl[static_cast<std::size_t>(y * block_size)];
      float sum_x = 0.0f, sum_y = 0.0f;
      if (inside && block_size % 4 == 0) {
        // The usual case: direct row pointers and explicit vector lanes (the compiler does not
        // reassociate a float sum by itself; the order stays fixed, so results are deterministic).
        const std::uint8_t* r0 = previous.ptr<std::uint8_t>(iy + y) + ix;
        const std::uint8_t* r1 = previous.ptr<std::uint8_t>(iy + y + 1) + ix;
        // GCC/Clang vector extensions: 4 float lanes, SSE2 on any x86-64 (wider vectors would
        // need a run-time dispatch like the SAD kernels).
        using V4f = float __attribute__((vector_size(16)));
        using V4u8 = std::uint8_t __attribute__((vector_size(4)));
        auto load4 = [](const std::uint8_t* p) {
          V4u8 v;
          std::memcpy(&v, p, sizeof v);
          return __builtin_convertvector(v, V4f);
        };
        auto loadf = [](const float* p) {
          V4f v;
          std::memcpy(&v, p, sizeof v);
          return v;
        };
        V4f lane_x = {}, lane_y = {};
        for (int x = 0; x < block_size; x += 4) {
          const V4f v = w00 * load4(r0 + x) + w10 * load4(r0 + x + 1) + w01 * load4(r1 + x) + w11 * load4(r1 + x + 1);
          const V4f r = v - loadf(t + x);
          lane_x += loadf(g_x + x) * r;
          lane_y += loadf(g_y + x) * r;
        }
        for (int k = 0; k < 4; ++k) {
          sum_x += lane_x[k];
          sum_y += lane_y[k];
        }
      } else {
        for (int x = 0; x < block_size; ++x) {
          const int ax = ix + x;
          const int ay = iy + y;
          const float v = w00 * pixel(previous, ax, ay) + w10 * pixel(previous, ax + 1, ay) +
                          w01 * pixel(previous, ax, ay + 1) + w11 * pixel(previous, ax + 1, ay + 1);
          const float r = v - t[x];
          sum_x += g_x[x] * r;
          sum_y += g_y[x] * r;
        }
      }
      bx += sum_x;
      by += sum_y;
    }
    const double step_x = (hyy * bx - hxy * by) / det;
    const double step_y = (hxx * by - hxy * bx) / det;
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
