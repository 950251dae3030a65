// Feature blocks (SPEC section 3 step 2): 32x32 tiles with enough 3x3 Sobel edge points.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

enum class FeatureRule {
  paper,    ///< fixed Sobel threshold (160): tuned on the paper's sharp-edged NTSC scenes
  adaptive  ///< per frame: the threshold follows the image's own gradient distribution
};

struct FeatureParams {
  int block_size = 32;        ///< grid pixels (field rows vertically when interlaced)
  FeatureRule rule = FeatureRule::adaptive;
  int sobel_threshold = 160;  ///< edge point: |Gx| + |Gy| >= this, 8-bit grey (paper; adaptive ceiling)
  int min_sobel_threshold = 40;    ///< adaptive floor: about 4x the Sobel response to 2-level noise
  double adaptive_quantile = 0.75; ///< adaptive: threshold = this quantile of |Gx| + |Gy| over the image
  int min_edge_points = 30;   ///< feature block: more than this many edge points
};

/// The threshold used on an image: sobel_threshold (paper), or the clamped quantile (adaptive).
struct FeatureStats {
  int threshold = 0;
};

struct BlockTile {
  int x = 0;  ///< top-left column, grid pixels
  int y = 0;  ///< top-left row, grid pixels
  int edge_points = 0;
  bool feature = false;
};

/// Tiles the grid image from the top-left with non-overlapping blocks (7x20 on a 240x640 field)
/// and counts edge points per block. The Sobel kernel reads one pixel beyond a block where the
/// image has it (replicated at the image border). `out` is reused.
FeatureStats selectFeatureBlocks(const cv::Mat& grey, const FeatureParams& params, std::vector<BlockTile>& out);

}  // namespace monoalt::vision
