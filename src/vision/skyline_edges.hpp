// Internal: edge points along a candidate line, on the fine feature grid and on the full-resolution input.
#pragma once

#include <array>

#include <opencv2/core.hpp>

#include "monoalt/vision/skyline.hpp"
#include "vision/skyline_geometry.hpp"

namespace monoalt::vision::skyline_detail {

/// A line's own local contrast on the fine grid (means 4-20 px either side, weighted along it).
struct LocalEdge {
  double wg = 1.0, wb = 0.0, wt = 0.0;  // projection on (grey, blueness, texture), side above positive
  double contrast = 0.0;                // step of the local side means, grey levels
  double separation = 0.0;              // ... over the spread of the projection within the sides
  double g_a = 0, g_b = 0, b_a = 0, b_b = 0, t_a = 0, t_b = 0;  // local side means
};

/// Edge points along `line` on the fine grid into ws.points_ and ws.strengths_: at every 8 px
/// along the chord of the support circle, the strongest step within +-band_px of the projection
/// of (grey, blueness, log texture) on the line's own local contrast, oriented so that the side
/// above is positive: the polarity of an edge is its own (a treeline is darker than the sky above
/// and the water below). Returns the number of positions searched; `le` gets the local contrast.
int fineEdgePoints(const Geometry& geo, const Radial& radial, const Line& line, double band_px, double min_step,
                   SkylineWorkspace& ws, LocalEdge& le);

/// Sub-pixel edge points along `line` on the full-resolution input into ws.points_ and
/// ws.strengths_: every `stride_px` along the chord, the maximum of the derivative of the
/// projection coef . (B, G, R) (or coef[0] x grey) across the line within +-band_px (1-px
/// samples, parabola through the peak). Returns positions searched.
int fullEdgePoints(const cv::Mat& img, const Geometry& geo, const Radial& radial, const Line& line,
                   const std::array<float, 3>& coef, double band_px, double stride_px, double min_step,
                   SkylineWorkspace& ws);

}  // namespace monoalt::vision::skyline_detail
