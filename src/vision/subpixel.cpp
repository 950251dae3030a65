// Sub-pixel fits on the SAD surface and an inverse-compositional Lucas-Kanade refinement.
#include "monoalt/vision/subpixel.hpp"

#include <algorithm>
#include <cmath>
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
  for (int y = 0; y < block_size; ++y) {
    for (int x = 0; x < block_size; ++x) {
      const int cx = block_x + x;
      const int cy = block_y + y;
      const auto i = static_cast<std::size_t>(y * block_size + x);
      tmpl[i] = pixel(current, cx, cy);
      gx[i] = 0.5f * (pixel(current, cx + 1, cy) - pixel(current, cx - 1, cy));
      gy[i] = 0.5f * (pixel(current, cx, cy + 1) - pixel(current, cx, cy - 1));
      hxx += double{gx[i]} * gx[i];
      hxy += double{gx[i]} * gy[i];
      hyy += double{gy[i]} * gy[i];
    }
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
      if (inside && block_size % 8 == 0) {
        // The usual case: direct row pointers and 8 explicit lanes (a float sum is not
        // reassociated by the compiler, so the lanes are what lets it vectorise; still
        // deterministic: the order is fixed in the source).
        const std::uint8_t* r0 = previous.ptr<std::uint8_t>(iy + y) + ix;
        const std::uint8_t* r1 = previous.ptr<std::uint8_t>(iy + y + 1) + ix;
        float lane_x[8] = {}, lane_y[8] = {};
        for (int x0 = 0; x0 < block_size; x0 += 8) {
          for (int k = 0; k < 8; ++k) {
            const int x = x0 + k;
            const float v = w00 * r0[x] + w10 * r0[x + 1] + w01 * r1[x] + w11 * r1[x + 1];
            const float r = v - t[x];
            lane_x[k] += g_x[x] * r;
            lane_y[k] += g_y[x] * r;
          }
        }
        for (int k = 0; k < 8; ++k) {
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
