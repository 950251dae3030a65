// How the skyline detector judges candidate lines: a coarse refinement screens them, the fine
// refinement and the score (straightness, contrast, sky and ground cues) rank them, and the
// uppermost of nearly as good parallel lines wins.
#include "vision/skyline_score.hpp"

#include <algorithm>
#include <cmath>

#include "vision/skyline_fit.hpp"

namespace monoalt::vision::skyline_detail {

namespace {

// A candidate whose coarse refinement scores under this fraction of the best one's is not
// refined further (it cannot win: the sky and ground cues scale a score by 0.05-1).
constexpr double kScreenFraction = 0.1;

/// Refines `cand` on the fine grid (6 px band, from its screened line) and sets its line and the
/// diagnostics of its edge and sides; `evidence` gets the local edge and side statistics.
void refineCandidate(const SkylineParams& params, const Geometry& geo, const Radial& radial, SkylineWorkspace& ws,
                     SkylineCandidate& cand, Evidence& evidence) {
  Line line = evidence.screened;
  LocalEdge le;
  const int samples = fineEdgePoints(geo, radial, line, 6.0, params.min_step, ws, le);
  if (ws.points_.size() >= 4) line = tukeyFit(ws.points_, ws.strengths_, geo.centre, 6.0, line, ws.weights_, 2);
  int inl = 0;
  double sq = 0.0;
  for (const cv::Point2d& p : ws.points_) {
    const double r = residual(p, line, geo.centre);
    if (std::abs(r) < 4.0) {
      ++inl;
      sq += r * r;
    }
  }
  const Sides sides = sideStats(radial, line, ws);
  cand.roll_deg = line.phi * kDegPerRad;
  cand.offset_px = line.rho;
  cand.coverage = samples > 0 ? static_cast<double>(inl) / samples : 0.0;
  cand.rms_px = inl > 0 ? std::sqrt(sq / inl) : 0.0;
  cand.step = le.contrast;
  cand.separation = le.separation;
  cand.sky_spread = std::sqrt(sides.var_ga + sides.var_ba);
  cand.ground_spread = std::sqrt(sides.var_gb + sides.var_bb);
  cand.sky_texture = le.t_a;
  cand.ground_texture = le.t_b;
  cand.sky_grey = le.g_a;
  cand.ground_grey = le.g_b;
  cand.sky_blue = le.b_a;
  cand.ground_blue = le.b_b;
  evidence.edge = le;
  evidence.sides = sides;
}

/// A refined candidate's score; sets its ground cue.
double candidateScore(const SkylineParams& params, bool colour, const LocalEdge& le, const Sides& sides,
                      SkylineCandidate& cand) {
  // Sky cues: brighter and bluer just above the line, smoother over the band above it. Each
  // counts, none is required (dusk skies are orange, night skies darker than sand, an
  // island's shore has the island above it).
  double cues = 0.0, n_cues = 0.0;
  cues += std::clamp((le.g_a - le.g_b) / 20.0, 0.0, 1.0);
  n_cues += 1.0;
  if (colour) {
    cues += std::clamp((le.b_a - le.b_b) / 20.0, 0.0, 1.0);
    n_cues += 1.0;
  }
  cues += sides.t_b > 0.0 ? std::clamp((sides.t_b - sides.t_a) / sides.t_b * 2.0, 0.0, 1.0) : 0.0;
  n_cues += 1.0;
  const double sky = cues / n_cues;
  // Ground cue: just below the line it is rougher than the sky far above (a line between two
  // bands of dusk sky has sky below it too).
  const double ground = std::clamp((sides.t_near_b / std::max(sides.t_far, 0.5) - 1.25) / 1.25, 0.0, 1.0);
  cand.ground_cue = ground;
  return cand.coverage * cand.coverage * cand.coverage * (0.5 + 0.5 * sky) * (0.1 + 0.9 * ground) *
         std::min(cand.separation, params.max_score_separation);
}

}  // namespace

void screenCandidates(const SkylineParams& params, const Geometry& geo, const Radial& radial, SkylineWorkspace& ws,
                      EvidenceSet& evidence) {
  for (std::size_t c = 0; c < ws.candidates_.size(); ++c) {
    const SkylineCandidate& cand = ws.candidates_[c];
    evidence[c].pre_score = -1.0;
    // Far weaker peaks are not worth refining (votes are saturated, so this is about length).
    if (cand.votes < params.min_candidate_votes * ws.candidates_[0].votes) continue;
    Line line{cand.roll_deg / kDegPerRad, cand.offset_px};
    LocalEdge le;
    const int samples = fineEdgePoints(geo, radial, line, 12.0, params.min_step, ws, le);
    if (ws.points_.size() >= 4) line = tukeyFit(ws.points_, ws.strengths_, geo.centre, 12.0, line, ws.weights_, 4);
    int inl = 0;
    for (const cv::Point2d& p : ws.points_) inl += std::abs(residual(p, line, geo.centre)) < 4.0 ? 1 : 0;
    const double cov = samples > 0 ? static_cast<double>(inl) / samples : 0.0;
    evidence[c].screened = line;
    evidence[c].pre_score = cov * cov * cov * std::min(le.separation, params.max_score_separation);
  }
}

int scoreCandidates(const SkylineParams& params, const Geometry& geo, const Radial& radial, bool colour,
                    SkylineWorkspace& ws, EvidenceSet& evidence) {
  double best_pre = 0.0;
  for (std::size_t c = 0; c < ws.candidates_.size(); ++c) best_pre = std::max(best_pre, evidence[c].pre_score);
  int best = -1;
  for (std::size_t c = 0; c < ws.candidates_.size(); ++c) {
    SkylineCandidate& cand = ws.candidates_[c];
    Evidence& ev = evidence[c];
    if (ev.pre_score < 0.0 || ev.pre_score < kScreenFraction * best_pre) continue;
    refineCandidate(params, geo, radial, ws, cand, ev);
    cand.score = candidateScore(params, colour, ev.edge, ev.sides, cand);
    // Two peaks that refined to the same line count once.
    for (std::size_t o = 0; o < c; ++o) {
      if (std::abs(ws.candidates_[o].roll_deg - cand.roll_deg) < 1.0 &&
          std::abs(ws.candidates_[o].offset_px - cand.offset_px) < 4.0) {
        cand.score = 0.0;
      }
    }
    if (best < 0 || cand.score > ws.candidates_[best].score) best = static_cast<int>(c);
  }
  return best;
}

// Fields, roads and shores below the horizon make straight edges parallel to it; the sky above
// makes none. Of nearly as good, nearly parallel candidates the uppermost is the horizon, if
// its edge (step times separation) is not much fainter (the glow bands of a dusk sky are).
int uppermostRival(const SkylineParams& params, const std::vector<SkylineCandidate>& candidates, int best) {
  const SkylineCandidate& b = candidates[best];
  int upper = best;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    const SkylineCandidate& o = candidates[c];
    if (o.score >= params.upper_candidate_score * b.score &&
        o.step * o.separation >= params.upper_candidate_strength * b.step * b.separation &&
        std::abs(o.roll_deg - b.roll_deg) <= 10.0 && o.offset_px < b.offset_px - 2.0 * kGapPx &&
        o.offset_px < candidates[upper].offset_px) {
      upper = static_cast<int>(c);
    }
  }
  return upper;
}

}  // namespace monoalt::vision::skyline_detail
