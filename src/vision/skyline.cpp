// Skyline detection: Hough vote of straight edges, candidates judged by the regions either side,
// the winner refitted to sub-pixel edge points of the full-resolution image (Tukey IRLS). Here:
// detectSkyline's steps and the rules that make its result valid.
#include "monoalt/vision/skyline.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>

#include "vision/skyline_fit.hpp"
#include "vision/skyline_geometry.hpp"
#include "vision/skyline_grid.hpp"
#include "vision/skyline_hough.hpp"
#include "vision/skyline_score.hpp"
#include "vision/skyline_sides.hpp"

namespace monoalt::vision {

const char* skylineStatusName(SkylineStatus s) {
  switch (s) {
    case SkylineStatus::ok: return "ok";
    case SkylineStatus::bad_input: return "bad_input";
    case SkylineStatus::dark: return "dark";
    case SkylineStatus::no_split: return "no_split";
    case SkylineStatus::weak_edge: return "weak_edge";
    case SkylineStatus::low_contrast: return "low_contrast";
    case SkylineStatus::sky_textured: return "sky_textured";
    case SkylineStatus::low_confidence: return "low_confidence";
    case SkylineStatus::not_straight: return "not_straight";
    case SkylineStatus::not_horizon: return "not_horizon";
  }
  return "unknown";
}

namespace {

using namespace skyline_detail;

/// The grids' geometry for an 8-bit grey or BGR input of at least 16 x 16 fine cells, else none.
std::optional<Geometry> inputGeometry(const cv::Mat& image, const SkylineParams& params) {
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return std::nullopt;
  Geometry geo;
  geo.rs = std::max(1, params.row_scale);
  geo.row_offset = params.row_offset_px;
  geo.fxi = kCellPx;
  geo.fyi = std::max(1, kCellPx / geo.rs);
  geo.nx = image.cols / geo.fxi;
  geo.ny = image.rows / geo.fyi;
  geo.setReciprocals();
  if (geo.nx < 16 || geo.ny < 16) return std::nullopt;
  const int frame_rows = image.rows * geo.rs;
  geo.centre = {0.5 * (image.cols - 1), 0.5 * (frame_rows - 1)};
  return geo;
}

/// The support circle: by default the one every roll keeps in view.
Radial supportCircle(const cv::Mat& image, const Geometry& geo, const SkylineParams& params) {
  const int frame_rows = image.rows * geo.rs;
  Radial radial;
  radial.r_zero =
      params.support_radius_px > 0.0 ? params.support_radius_px : 0.5 * std::min(image.cols, frame_rows) + 10.0;
  radial.r_full = std::max(0.0, radial.r_zero - params.support_taper_px);
  return radial;
}

/// Hough accumulator over (phi, rho): 1-degree bins over the roll range, offsets within the circle.
Hough houghBins(const Radial& radial, int max_deg) {
  Hough h;
  h.phi0_deg = -max_deg;
  h.n_phi = 2 * max_deg + 1;
  h.rho_max = radial.r_zero;
  h.n_rho = static_cast<int>(2.0 * h.rho_max / kHoughRhoPx) + 1;
  return h;
}

/// The candidate lines in ws.candidates_: the straight edges across the support circle, as the
/// strongest peaks of a Hough vote on the feature grid.
void findCandidates(const cv::Mat& image, const Geometry& geo, const Radial& radial, const SkylineParams& params,
                    SkylineWorkspace& ws) {
  const int max_deg = static_cast<int>(std::ceil(params.max_roll_deg));
  const Hough hough = houghBins(radial, max_deg);
  buildFeatureGrid(image, geo, ws);
  prepareCoarseGeometry(geo, radial, max_deg, ws);
  buildCellTable(ws);
  houghVote(params, hough, image.channels() == 3, ws);
  houghCandidates(params, hough, ws);
}

/// The result's line, fit and side diagnostics from the winner `win` and its refit.
void describe(const Radial& radial, const SkylineParams& params, const SkylineCandidate& win, const Sides& sides,
              const Refit& fit, const SkylineWorkspace& ws, SkylineResult& res) {
  res.samples = fit.samples;
  res.edge_points = fit.edge_points;
  res.inliers = fit.inliers;
  res.rms_px = fit.rms_px;
  res.residual_correlation = fit.residual_correlation;
  res.roll_deg = fit.line.phi * kDegPerRad;
  res.horizon_offset_px = fit.line.rho;
  res.coverage = win.coverage;
  res.separation = win.separation;
  res.sky_mean_grey = sides.g_a;
  res.ground_mean_grey = sides.g_b;
  res.sky_texture = sides.t_a;
  res.ground_texture = sides.t_b;
  const SmoothFractions smooth = smoothFractions(radial, fit.line, ws, params.max_sky_texture);
  res.sky_smooth_fraction = smooth.above;
  res.ground_smooth_fraction = smooth.below;
  res.far_sky_grey = smooth.far_grey;
}

/// The validity rules: confidence from coverage and separation, then the first rule the result
/// fails names its status (SkylineParams, design note 4).
void classify(const SkylineParams& params, SkylineResult& res) {
  const double coverage_score = std::clamp((res.coverage - 0.3) / 0.5, 0.0, 1.0);
  const double contrast_score = std::clamp((res.separation - 1.0) / 2.0, 0.0, 1.0);
  res.confidence = coverage_score * contrast_score;
  if (std::max(res.sky_mean_grey, res.ground_mean_grey) < params.dark_level) {
    res.status = SkylineStatus::dark;
  } else if (res.coverage < params.min_coverage) {
    res.status = SkylineStatus::weak_edge;
  } else if (res.separation < params.min_separation) {
    res.status = SkylineStatus::low_contrast;
  } else if (res.sky_smooth_fraction < params.min_sky_smooth_fraction ||
             res.sky_smooth_fraction < res.ground_smooth_fraction + params.min_smooth_margin) {
    res.status = SkylineStatus::sky_textured;
  } else if (res.confidence < params.min_confidence) {
    res.status = SkylineStatus::low_confidence;
  } else if (res.rms_px > (res.samples > 0 ? 1.0 : 2.0) * params.max_rms_px ||
             (res.rms_px > params.wander_rms_px && res.residual_correlation > params.max_residual_correlation)) {
    res.status = SkylineStatus::not_straight;
  } else if (res.ground_smooth_fraction > params.max_ground_smooth_fraction) {
    res.status = SkylineStatus::not_horizon;
  } else {
    res.status = SkylineStatus::ok;
    res.valid = true;
  }
  if (!res.valid) res.confidence = std::min(res.confidence, 0.5 * params.min_confidence);
}

/// Candidate `c` refitted on the full-resolution image, described and classified into `res`.
void judge(const cv::Mat& image, const Geometry& geo, const Radial& radial, const SkylineParams& params, int c,
           const EvidenceSet& evidence, SkylineWorkspace& ws, SkylineResult& res) {
  const SkylineCandidate& cand = ws.candidates_[c];
  const Refit fit = refitOnInput(image, geo, radial, params, Line{cand.roll_deg / kDegPerRad, cand.offset_px},
                                 evidence[c].edge, ws);
  describe(radial, params, cand, evidence[c].sides, fit, ws, res);
  classify(params, res);
}

}  // namespace

bool SkylinePrior::admits(double line_roll_deg, double line_offset_px) const {
  return std::abs(line_roll_deg - roll_deg) <= roll_tolerance_deg &&
         std::abs(line_offset_px - offset_px) <= offset_tolerance_px;
}

SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& ws) {
  return detectSkyline(image, params, ws, nullptr);
}

namespace {

/// The candidates `use` admits other than `skip`, refined ones only (a score), best score first.
template <typename Use>
int candidatesByScore(const SkylineWorkspace& ws, int skip, Use use, std::array<int, kMaxCandidates>& order) {
  int n = 0;
  for (int c = 0; c < static_cast<int>(ws.candidates_.size()); ++c)
    if (c != skip && ws.candidates_[c].score > 0.0 && use(ws.candidates_[c])) order[n++] = c;
  std::sort(order.begin(), order.begin() + n,
            [&ws](int a, int b) { return ws.candidates_[a].score > ws.candidates_[b].score; });
  return n;
}

}  // namespace

SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& ws,
                            const SkylinePrior* prior) {
  SkylineResult res;
  const std::optional<Geometry> geo = inputGeometry(image, params);
  if (!geo) return res;
  const Radial radial = supportCircle(image, *geo, params);
  findCandidates(image, *geo, radial, params, ws);
  res.candidates = static_cast<int>(ws.candidates_.size());
  if (ws.candidates_.empty()) {
    res.status = SkylineStatus::no_split;
    return res;
  }

  // Judge the candidates: screen them on a coarse refinement, then refine and score the rest by
  // their straightness over the whole support chord and how much their upper side looks like sky.
  EvidenceSet evidence{};
  screenCandidates(params, *geo, radial, ws, evidence);
  const int best = scoreCandidates(params, *geo, radial, image.channels() == 3, ws, evidence);
  const int winner = uppermostRival(params, ws.candidates_, best);

  // Refine the winner on the full-resolution image, in its own projection.
  judge(image, *geo, radial, params, winner, evidence, ws, res);
  std::array<int, kMaxCandidates> order{};
  if (res.status == SkylineStatus::not_straight || res.status == SkylineStatus::not_horizon) {
    // A line-like thing that is not the horizon: the next candidates by score may be (the horizon
    // below a cable). The winner's refusal stands if none is valid.
    const int n = candidatesByScore(ws, winner, [](const SkylineCandidate&) { return true; }, order);
    // A next line counts only with the sky coming down to it, as it does under a cable: the band
    // just above it about as bright as the sky far above. The edge of a dark road below a horizon
    // refused for the smooth road under it has the road above it, not sky.
    for (int k = 0; k < std::min(n, params.fallback_candidates); ++k) {
      SkylineResult next;
      next.candidates = res.candidates;
      judge(image, *geo, radial, params, order[k], evidence, ws, next);
      if (next.valid && next.rms_px <= 0.5 * params.max_rms_px &&
          std::abs(next.sky_mean_grey - next.far_sky_grey) <= params.max_fallback_sky_step) {
        res = next;
        break;
      }
    }
  }
  if (!prior || (res.valid && prior->admits(res.roll_deg, res.horizon_offset_px))) return res;

  // The caller expects the line elsewhere (the tracked horizon, carried on by the gyro), and this
  // one is not there or not valid: a valid candidate where it is expected is the horizon seen
  // again (a rail or a field edge parallel to it won this field). None: this result stands.
  const int n = candidatesByScore(
      ws, winner, [prior](const SkylineCandidate& c) { return prior->admits(c.roll_deg, c.offset_px); }, order);
  for (int k = 0; k < n; ++k) {
    SkylineResult near;
    near.candidates = res.candidates;
    judge(image, *geo, radial, params, order[k], evidence, ws, near);
    if (near.valid && prior->admits(near.roll_deg, near.horizon_offset_px)) {
      near.from_prior = true;
      return near;
    }
  }
  return res;
}

}  // namespace monoalt::vision
