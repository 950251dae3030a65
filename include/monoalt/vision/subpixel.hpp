// Sub-pixel refinement of an integer SAD match (SPEC section 3 step 4).
#pragma once

#include <cstdint>

#include <opencv2/core.hpp>

namespace monoalt::vision {

enum class SubpixelFit {
  equiangular,  ///< V-shaped line fit: the right model for an absolute-difference cost
  parabola,     ///< classic parabola: biased toward whole pixels on SAD
  lucas_kanade  ///< gradient-based (inverse-compositional) translation from the integer match
};

/// Offset in [-0.5, 0.5] of the V through (−1, s_m), (0, s_0), (+1, s_p); 0 if flat.
double equiangularOffset(double s_m, double s_0, double s_p);
/// Offset in [-0.5, 0.5] of the parabola through the same points; 0 if degenerate.
double parabolaOffset(double s_m, double s_0, double s_p);

struct LucasKanadeParams {
  int max_iterations = 8;
  double tolerance_px = 1e-3;
  double max_step_px = 1.0;  ///< give up (return false) if the refined point leaves +-this of the start
};

/// Refines the translation (dx, dy) of the block at (block_x, block_y) of `current` against
/// `previous`, starting from an integer match, minimising the sum of squared differences with
/// bilinear interpolation. Returns false (leaving dx, dy untouched) if it diverges, the
/// gradient matrix is singular or block_size is outside 1-256.
bool refineLucasKanade(const cv::Mat& current, const cv::Mat& previous, int block_x, int block_y, int block_size,
                       double& dx, double& dy, const LucasKanadeParams& params = {});

}  // namespace monoalt::vision
