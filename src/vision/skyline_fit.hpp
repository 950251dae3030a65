// Internal: robust line fits to edge points, and the winning candidate's refit on the full-resolution input.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/vision/skyline.hpp"
#include "vision/skyline_edges.hpp"
#include "vision/skyline_geometry.hpp"

namespace monoalt::vision::skyline_detail {

/// Tukey-biweight IRLS of a line to points with strengths, starting from `line`; `w` is scratch.
Line tukeyFit(const std::vector<cv::Point2d>& pts, const std::vector<double>& strength, const cv::Point2d& centre,
              double scale_px, Line line, std::vector<double>& w, int iterations);

/// The final line and its fit's diagnostics (SkylineResult's fields of the same names).
struct Refit {
  Line line;
  int samples = 0, edge_points = 0, inliers = 0;
  double rms_px = 0.0;
  /// Lag-one correlation of the inliers' residuals in order along the line (neighbouring samples
  /// only): about 0 for a straight edge seen through noise, near 1 for one that wanders (a
  /// treeline's crowns, a ridge). 0 with fewer than 8 neighbouring pairs.
  double residual_correlation = 0.0;
};

/// The winner's line refitted to sub-pixel edge points of the full-resolution input in its own
/// projection `edge` (Tukey IRLS with a MAD scale), or its fine-grid line `fine_line` where that
/// refit cannot be trusted.
Refit refitOnInput(const cv::Mat& image, const Geometry& geo, const Radial& radial, const SkylineParams& params,
                   const Line& fine_line, const LocalEdge& edge, SkylineWorkspace& ws);

}  // namespace monoalt::vision::skyline_detail
