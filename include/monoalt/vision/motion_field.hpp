// The downward vision stages joined: feature blocks, SAD matching, sub-pixel refinement, trust,
// direction. Input: two grid images (fields); output: per-block vectors in frame pixels.
#pragma once

#include <functional>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/vision/block_matcher.hpp"
#include "monoalt/vision/direction.hpp"
#include "monoalt/vision/feature_blocks.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/lens.hpp"
#include "monoalt/vision/smoothing.hpp"
#include "monoalt/vision/subpixel.hpp"
#include "monoalt/vision/trust.hpp"

namespace monoalt::vision {

struct MotionParams {
  FieldParams field;
  FeatureParams features;
  int search_x_px = 32;  ///< search half-range, frame pixels (u)
  int search_y_px = 32;  ///< search half-range, frame pixels (v); 16 field rows when interlaced
  bool subpixel = true;
  SubpixelFit subpixel_fit = SubpixelFit::lucas_kanade;  // measured best; see docs/accuracy.md
  double lk_presmooth_sigma = 1.5;  ///< Gaussian pre-smoothing for lucas_kanade, grid pixels (0 = none)
  TrustParams trust;
  DirectionParams direction;
  cv::Point2d principal_point_px{319.5, 239.5};  ///< frame pixels
  /// The lens: with distortion, block centres and vectors are undistorted before the direction
  /// (and so before the disparity) uses them; without, nothing is touched.
  LensModel lens;
  /// SAD_2 of every block as the reference has it, rather than only as far as the trust rule needs
  /// it (the statuses, and so every output, are the same either way; exact costs more time).
  bool exact_second_sad = false;
  /// Threads the runtime (DownwardPipeline) splits the blocks between; the analyser starts none.
  int threads = 1;

  [[nodiscard]] SearchParams search() const {
    SearchParams p{features.block_size, search_x_px, search_y_px / rowScale(field)};
    if (!exact_second_sad) p.second = secondSadNeed(trust, features.block_size);
    return p;
  }
};

struct BlockMotion {
  BlockTile tile;               ///< grid position and edge points
  cv::Point2d centre_px;        ///< block centre, frame pixels
  BlockStatus status = BlockStatus::featureless;
  MatchResult match;            ///< integer result, grid units
  double u_px = 0.0;            ///< refined motion vector, frame pixels
  double v_px = 0.0;
  bool direction_vector = false;
};

struct MotionField {
  std::vector<BlockMotion> blocks;
  int feature_blocks = 0;
  int trusted_blocks = 0;
  int sobel_threshold = 0;  ///< the edge threshold used on this frame
  DirectionResult direction;
};

/// Runs work(0), ..., work(parts - 1), possibly at the same time on other threads, and returns
/// when all of them are done. The parts write disjoint data, so any order gives the same result.
using PartsExecutor = std::function<void(int parts, const std::function<void(int part)>& work)>;

/// Reusable analyser: holds scratch buffers so a frame pair allocates nothing once warm.
/// Deterministic; no I/O, no threads of its own.
class MotionAnalyser {
public:
  explicit MotionAnalyser(MotionParams params);
  /// Splits the blocks' matching and sub-pixel refinement into `parts` parts (every parts-th
  /// block) run by `executor` (e.g. on two threads); the result is bit for bit that of one part.
  /// parts <= 1 or no executor: everything in order on the caller's thread.
  void setExecutor(int parts, PartsExecutor executor);
  /// `previous` and `current` are grid images from extractField (same size).
  const MotionField& analyse(const cv::Mat& previous, const cv::Mat& current);
  [[nodiscard]] const MotionParams& params() const { return params_; }
  [[nodiscard]] const MotionField& result() const { return field_; }

private:
  /// Matching and sub-pixel refinement of every parts-th block from `part` (frame_floor: rule (a)).
  void matchPart(const cv::Mat& previous, const cv::Mat& current, int part, int parts);
  void refinePart(const cv::Mat& lk_previous, const cv::Mat& lk_current, double frame_floor, int part, int parts);
  /// Runs work(part, parts) for every part. The executor's std::function holds two pointers (no
  /// allocation: it fits the function's own storage), not the caller's lambda.
  template <typename Work>
  void forEachPart(Work&& work) {
    if (parts_ <= 1) {
      work(0, 1);
      return;
    }
    auto* w = &work;
    const int parts = parts_;
    executor_(parts, [w, parts](int part) { (*w)(part, parts); });
  }

  MotionParams params_;
  int parts_ = 1;
  PartsExecutor executor_;
  std::vector<MatchWorkspace> workspaces_{1};
  BlockSums previous_sums_;
  std::vector<BlockTile> tiles_;
  std::vector<MotionVector> vectors_;
  std::vector<std::size_t> vector_block_;
  std::vector<double> floors_;
  std::optional<GaussianSmoother> smoother_;  ///< when lk_presmooth_sigma > 0
  cv::Mat smooth_previous_, smooth_current_, last_current_;
  MotionField field_;
};

}  // namespace monoalt::vision
