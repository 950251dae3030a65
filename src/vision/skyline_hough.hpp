// Internal: the skyline detector's Hough vote of straight edges and its candidate lines.
#pragma once

#include "monoalt/vision/skyline.hpp"

namespace monoalt::vision::skyline_detail {

/// The accumulator's bins over (phi, rho).
struct Hough {
  int n_phi = 0, n_rho = 0;
  double phi0_deg = 0.0;  // angle of bin 0
  double rho_max = 0.0;   // rho of bin 0 is -rho_max
};

/// Every coarse cell with a gradient votes for the lines through it within a few degrees of the
/// edge orientation, weighted by gradient and radial weight; grey, log texture and blueness all
/// vote. Fills ws.hough_.
void houghVote(const SkylineParams& params, const Hough& h, bool colour, SkylineWorkspace& ws);

/// The strongest peaks of ws.hough_, apart from each other, as ws.candidates_ (roll, offset and
/// votes only, strongest first).
void houghCandidates(const SkylineParams& params, const Hough& h, SkylineWorkspace& ws);

}  // namespace monoalt::vision::skyline_detail
