// Internal: how the skyline detector judges its candidate lines (screen, score, the uppermost rule).
#pragma once

#include <array>

#include "monoalt/vision/skyline.hpp"
#include "vision/skyline_edges.hpp"
#include "vision/skyline_geometry.hpp"
#include "vision/skyline_sides.hpp"

namespace monoalt::vision::skyline_detail {

/// What judging one candidate finds beside its SkylineCandidate fields (the winner's go on to the
/// final fit and the result).
struct Evidence {
  Line screened;            // the line after the coarse refinement
  double pre_score = -1.0;  // its coverage^3 x separation; -1: not refined
  LocalEdge edge;           // its local contrast on the fine grid after the fine refinement
  Sides sides;              // and the statistics either side of it
};
using EvidenceSet = std::array<Evidence, kMaxCandidates>;

/// Every candidate not far weaker than the strongest gets the coarse (12 px) refinement, and its
/// straightness x contrast there (coverage^3 x separation, the score without the sky and ground
/// cues) decides whether it is worth the fine refinement and the side statistics.
void screenCandidates(const SkylineParams& params, const Geometry& geo, const Radial& radial, SkylineWorkspace& ws,
                      EvidenceSet& evidence);

/// Refines each candidate that passed the screen on the fine grid and scores it: coverage of the
/// support chord cubed x local separation x sky cues above x a ground cue below. Updates
/// ws.candidates_ (line, diagnostics, score) and `evidence`; returns the best one's index.
int scoreCandidates(const SkylineParams& params, const Geometry& geo, const Radial& radial, bool colour,
                    SkylineWorkspace& ws, EvidenceSet& evidence);

/// Of nearly as good, nearly parallel candidates above `best`, the uppermost (or `best`).
int uppermostRival(const SkylineParams& params, const std::vector<SkylineCandidate>& candidates, int best);

}  // namespace monoalt::vision::skyline_detail
