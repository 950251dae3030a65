// Joins the downward vision stages for one frame pair.
#include "monoalt/vision/motion_field.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace monoalt::vision {

namespace {

/// Same size, type and pixels (row by row: either image may be a strided view).
bool samePixels(const cv::Mat& a, const cv::Mat& b) {
  if (a.empty() || a.size() != b.size() || a.type() != b.type()) return false;
  const std::size_t row_bytes = static_cast<std::size_t>(a.cols) * a.elemSize();
  for (int r = 0; r < a.rows; ++r) {
    if (std::memcmp(a.ptr(r), b.ptr(r), row_bytes) != 0) return false;
  }
  return true;
}

}  // namespace

MotionAnalyser::MotionAnalyser(MotionParams params) : params_(params) {
  if (params_.lk_presmooth_sigma > 0.0) smoother_.emplace(params_.lk_presmooth_sigma);
}

void MotionAnalyser::setExecutor(int parts, PartsExecutor executor) {
  parts_ = executor && parts > 1 ? parts : 1;
  executor_ = parts_ > 1 ? std::move(executor) : PartsExecutor{};
  workspaces_.resize(static_cast<std::size_t>(parts_));
}

void MotionAnalyser::matchPart(const cv::Mat& previous, const cv::Mat& current, int part, int parts) {
  const SearchParams search = params_.search();
  MatchWorkspace& workspace = workspaces_[static_cast<std::size_t>(part)];
  MatchHint last;  // a block without a match in the last pair starts from the last block matched here
  for (std::size_t i = static_cast<std::size_t>(part); i < field_.blocks.size(); i += static_cast<std::size_t>(parts)) {
    BlockMotion& b = field_.blocks[i];
    if (!b.tile.feature) continue;
    // The hint (the last pair's match) was left in b.match by analyse(). It orders the search (a
    // good one prunes far more), never changes its result.
    const MatchHint hint = b.match.valid ? MatchHint{true, b.match.dx, b.match.dy} : last;
    b.match = matchBlock(current, previous, previous_sums_, b.tile.x, b.tile.y, search, workspace, hint);
    if (b.match.valid) last = {true, b.match.dx, b.match.dy};
  }
}

void MotionAnalyser::refinePart(const cv::Mat& lk_previous, const cv::Mat& lk_current, double frame_floor, int part,
                                int parts) {
  const int bs = params_.features.block_size;
  const double row_scale = rowScale(params_.field);
  for (std::size_t i = static_cast<std::size_t>(part); i < field_.blocks.size(); i += static_cast<std::size_t>(parts)) {
    BlockMotion& b = field_.blocks[i];
    if (!b.tile.feature) continue;
    b.status = judgeMatch(b.match, bs, params_.trust, frame_floor);
    if (b.status != BlockStatus::trusted) continue;
    double dx = b.match.dx;
    double dy = b.match.dy;
    if (params_.subpixel) {
      const auto& n = b.match.neighbour_sad;
      const double s0 = b.match.sad_min;
      switch (params_.subpixel_fit) {
        case SubpixelFit::equiangular:
          dx += equiangularOffset(n[0], s0, n[1]);
          dy += equiangularOffset(n[2], s0, n[3]);
          break;
        case SubpixelFit::parabola:
          dx += parabolaOffset(n[0], s0, n[1]);
          dy += parabolaOffset(n[2], s0, n[3]);
          break;
        case SubpixelFit::lucas_kanade:
          // Start from the equiangular estimate; it is kept if the gradient refinement fails.
          dx += equiangularOffset(n[0], s0, n[1]);
          dy += equiangularOffset(n[2], s0, n[3]);
          refineLucasKanade(lk_current, lk_previous, b.tile.x, b.tile.y, bs, dx, dy);
          break;
      }
    }
    b.u_px = dx;
    b.v_px = dy * row_scale;
  }
}

const MotionField& MotionAnalyser::analyse(const cv::Mat& previous, const cv::Mat& current) {
  if (previous.size() != current.size()) throw std::invalid_argument("MotionAnalyser: image sizes differ");
  const int bs = params_.features.block_size;
  const double row_scale = rowScale(params_.field);
  const double row_offset = rowOffset(params_.field);
  field_.sobel_threshold = selectFeatureBlocks(current, params_.features, tiles_).threshold;
  // The last pair's matches start this pair's searches (the same tiling, so the same blocks).
  const bool have_hints = field_.blocks.size() == tiles_.size();
  previous_sums_.build(previous);
  field_.blocks.resize(tiles_.size());
  field_.feature_blocks = 0;
  field_.trusted_blocks = 0;
  vectors_.clear();
  vector_block_.clear();
  floors_.clear();
  for (std::size_t i = 0; i < tiles_.size(); ++i) {
    BlockMotion& b = field_.blocks[i];
    MatchResult hint;  // matchPart starts this block's search from the last pair's match
    if (have_hints && b.match.valid) hint = b.match;
    b = BlockMotion{};
    b.tile = tiles_[i];
    if (b.tile.feature) {
      b.match.valid = hint.valid;
      b.match.dx = hint.dx;
      b.match.dy = hint.dy;
    }
    // Grid pixel (x, r) is frame pixel (x, r * scale + offset); centres use pixel-centre coordinates.
    b.centre_px = {b.tile.x + (bs - 1) / 2.0, (b.tile.y + (bs - 1) / 2.0) * row_scale + row_offset};
    if (b.tile.feature) ++field_.feature_blocks;
  }
  forEachPart([&](int part, int parts) { matchPart(previous, current, part, parts); });
  for (const BlockMotion& b : field_.blocks) {
    if (b.tile.feature && b.match.valid) floors_.push_back(sadCone(b.match).floor);
  }
  // The frame's noise floor sets the scale of the adaptive rule (a); the lower quartile, so that
  // occlusions covering most of the image cannot raise it.
  double frame_floor = 0.0;
  if (!floors_.empty()) {
    auto mid = floors_.begin() + static_cast<std::ptrdiff_t>(floors_.size() / 4);
    std::nth_element(floors_.begin(), mid, floors_.end());
    frame_floor = *mid;
  }
  // Gradient refinement on lightly smoothed images: the smoothing removes the aliased detail that
  // biases a bilinear fit (worst on interlaced fields, sampled every other row).
  cv::Mat lk_previous = previous, lk_current = current;
  if (params_.subpixel && params_.subpixel_fit == SubpixelFit::lucas_kanade && params_.lk_presmooth_sigma > 0.0) {
    // In a stream this frame's previous image is the last call's current one: reuse its smoothed
    // copy when the pixels are the same (checked, not assumed: a caller may reuse buffers).
    const bool same_as_last = samePixels(last_current_, previous);
    auto smooth = [this](const cv::Mat& src, cv::Mat& dst) { smoother_->apply(src, dst); };
    if (same_as_last) {
      std::swap(smooth_previous_, smooth_current_);
    } else {
      smooth(previous, smooth_previous_);
    }
    smooth(current, smooth_current_);
    current.copyTo(last_current_);
    lk_previous = smooth_previous_;
    lk_current = smooth_current_;
  }
  forEachPart([&](int part, int parts) { refinePart(lk_previous, lk_current, frame_floor, part, parts); });
  // The matching ran on the distorted image; the geometry from here on is the pinhole camera's.
  undistortMotion(field_, params_.lens);
  for (std::size_t i = 0; i < field_.blocks.size(); ++i) {
    const BlockMotion& b = field_.blocks[i];
    if (b.status != BlockStatus::trusted) continue;
    ++field_.trusted_blocks;
    vectors_.push_back({b.u_px, b.v_px, b.centre_px});
    vector_block_.push_back(i);
  }
  findDirection(vectors_, params_.principal_point_px, params_.direction, field_.direction);
  for (std::size_t k = 0; k < vectors_.size(); ++k) {
    field_.blocks[vector_block_[k]].direction_vector = field_.direction.is_direction_vector[k];
  }
  return field_;
}

}  // namespace monoalt::vision
