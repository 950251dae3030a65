// Sobel edge-point counts per block: one pass computes |Gx| + |Gy|, the adaptive rule finds its
// quantile by bisection over counting passes, and a last pass counts the edge points per block;
// the per-pixel work is in run-time-dispatched SIMD kernels (feature_kernels.cpp).
#include "monoalt/vision/feature_blocks.hpp"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>

#include "vision/feature_kernels.hpp"

namespace monoalt::vision {

FeatureStats selectFeatureBlocks(const cv::Mat& grey, const FeatureParams& params, std::vector<BlockTile>& out) {
  if (grey.type() != CV_8UC1) throw std::invalid_argument("selectFeatureBlocks: expected 8-bit grey");
  const int bs = params.block_size;
  const int cols = grey.cols / bs;
  const int rows = grey.rows / bs;
  const int width = cols * bs;
  const int height = rows * bs;
  out.assign(static_cast<std::size_t>(cols * rows), BlockTile{});
  for (int by = 0; by < rows; ++by) {
    for (int bx = 0; bx < cols; ++bx) {
      BlockTile& t = out[static_cast<std::size_t>(by * cols + bx)];
      t.x = bx * bs;
      t.y = by * bs;
    }
  }
  FeatureStats stats;
  if (cols == 0 || rows == 0) return stats;
  // |Gx| + |Gy| of the 3x3 Sobel is at most 8 * 255 = 2040.
  thread_local cv::Mat magnitude;
  magnitude.create(height, width, CV_16UC1);
  const int cap = std::max(params.min_sobel_threshold, params.sobel_threshold);
  const int last_row = grey.rows - 1;
  for (int y = 0; y < height; ++y) {
    detail::sobelMagnitudeRow(grey.ptr<std::uint8_t>(std::max(y - 1, 0)), grey.ptr<std::uint8_t>(y),
                              grey.ptr<std::uint8_t>(std::min(y + 1, last_row)), grey.cols, width,
                              magnitude.ptr<std::uint16_t>(y));
  }
  stats.threshold = params.sobel_threshold;
  if (params.rule == FeatureRule::adaptive) {
    // The threshold is the least q with more than `target` magnitudes <= q, clamped to
    // [min_sobel_threshold, cap]: only q inside that range matters, so a bisection with one
    // counting pass per step (vectorised, unlike a histogram's scattered increments) finds it.
    const auto target = static_cast<std::uint64_t>(params.adaptive_quantile * double(width) * double(height));
    const auto* all = magnitude.ptr<std::uint16_t>(0);
    const std::size_t total = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
    auto atMost = [&](int q) {  // number of magnitudes <= q
      return detail::countAtMost(all, total, static_cast<std::uint16_t>(std::clamp(q, 0, 0xFFFF)));
    };
    const int lo = params.min_sobel_threshold;
    if (lo >= cap || atMost(lo) > target) {
      stats.threshold = lo;
    } else if (atMost(cap - 1) <= target) {
      stats.threshold = cap;
    } else {
      int below = lo, above = cap - 1;  // atMost(below) <= target < atMost(above)
      while (above - below > 1) {
        const int mid = below + (above - below) / 2;
        (atMost(mid) > target ? above : below) = mid;
      }
      stats.threshold = above;
    }
  }
  const auto threshold = static_cast<std::uint16_t>(stats.threshold);
  thread_local std::vector<int> counts;
  counts.assign(out.size(), 0);
  for (int y = 0; y < height; ++y) {
    const auto* mag = magnitude.ptr<std::uint16_t>(y);
    detail::countAtLeastPerBlock(mag, cols, bs, threshold, &counts[static_cast<std::size_t>((y / bs) * cols)]);
  }
  for (std::size_t i = 0; i < out.size(); ++i) out[i].edge_points = counts[i];
  for (BlockTile& t : out) t.feature = t.edge_points > params.min_edge_points;
  return stats;
}

}  // namespace monoalt::vision
