// Internal: statistics of the regions either side of a candidate line, over the coarse cell table.
#pragma once

#include "monoalt/vision/skyline.hpp"
#include "vision/skyline_geometry.hpp"

namespace monoalt::vision::skyline_detail {

/// Side statistics of a line on the coarse grid: mean grey, blueness, texture, spread (a = above,
/// b = below, within kGapPx .. kBandPx of the line).
struct Sides {
  double n_a = 0, n_b = 0;
  double g_a = 0, g_b = 0, b_a = 0, b_b = 0, t_a = 0, t_b = 0;
  double var_ga = 0, var_gb = 0, var_ba = 0, var_bb = 0;
  double t_near_b = 0;  // mean texture just below the line (kGapPx..kNearPx)
  double t_far = 0;     // mean texture of the strip of the support circle farthest above
};

Sides sideStats(const Radial& radial, const Line& line, const SkylineWorkspace& ws);

/// Fractions (by radial weight) of smooth coarse cells above and below a line.
struct SmoothFractions {
  double above = 0.0, below = 0.0;
  double far_grey = 0.0;  ///< mean grey of the strip above (the sky's, where it is sky)
};

/// Smooth: texture under half the mean texture below the line and under `max_sky_texture`. Above
/// is the part of the support circle farthest above the line (within kFarStripPx of its top: the
/// sky, even when an island or a treeline stands on the horizon), below the whole part below it.
SmoothFractions smoothFractions(const Radial& radial, const Line& line, const SkylineWorkspace& ws,
                                double max_sky_texture);

}  // namespace monoalt::vision::skyline_detail
