// Skyline (horizon) detection on a forward frame (SPEC section 4): roll, horizon offset, confidence.
#pragma once

#include <array>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

/// Tuning of detectSkyline. Lengths are in full-frame pixels, levels in 8-bit grey levels.
///
/// Design: the horizon is taken to be the straight boundary that spans the view (an island,
/// a treeline or a ridge stands on it; fields, roads and rails lie parallel below it).
/// 1. Grey, blueness (B - R) and texture (log of the smaller neighbour difference) are averaged
///    on a 4-px grid; on an 8-px grid every gradient votes for lines within +-2 degrees of its
///    orientation (Hough, saturated votes so length counts more than contrast).
/// 2. Each of the strongest peaks is refined on the 4-px grid in the projection of its own local
///    contrast (so a treeline darker than the sky above and the water below is located); those
///    whose first refinement is straight and contrasted enough are refined again and
///    scored: coverage of the support chord cubed x local separation x sky cues above
///    (brighter, bluer, smoother) x a ground cue below (rougher than the sky far above). Of
///    nearly as good, nearly parallel candidates the uppermost wins if its edge is not much
///    fainter: the horizon over a guard rail.
/// 3. The winner is refitted to sub-pixel edge points of the full-resolution image (derivative
///    peak down the input column, or along the normal for a line steeper than 41 degrees;
///    parabola) by Tukey IRLS with a MAD scale.
/// 4. Valid only with enough coverage and separation, not dark, and a smooth strip (sky) at the
///    top of the support circle, smooth more often than the part below the line; straight at the
///    pixel (a ridge, a dune crest or a field edge is not, nor a treeline that wanders smoothly
///    about its line) and with ground below it, not more sky (a cable or a bridge across the
///    sky). A winner refused for either of the last two gives way to the next candidates by
///    score (the horizon below a cable), if the sky comes down to them (the band just above as
///    bright as the strip far above: not a road's edge under a horizon refused for the road).
/// Evidence is weighted by distance from the image centre only (`support_radius_px`), so the
/// part of the scene that decides the line turns rigidly with the camera: a rolling aircraft
/// sees the same line turn, not a different one. A horizon farther than support_radius_px from
/// the centre is not looked for.
struct SkylineParams {
  /// Full-frame pixel rows per input row: 2 for one field of an interlaced frame, 1 for a frame.
  int row_scale = 1;
  /// Full-frame row of input row 0 (1 for the bottom field), so offsets stay exact per field.
  double row_offset_px = 0.0;
  double max_roll_deg = 60.0;  ///< search range; the flight envelope is +-45
  /// Evidence weight 1 within support_radius_px - support_taper_px of the centre, 0 beyond
  /// support_radius_px; 0 = half the smaller image side (the circle every roll keeps in view).
  double support_radius_px = 0.0;
  double support_taper_px = 60.0;
  int max_candidates = 8;           ///< Hough peaks refined and judged (at most 16)
  double min_candidate_votes = 0.15;  ///< ... of at least this fraction of the strongest peak's votes
  double max_score_separation = 8.0;  ///< separation counts in a candidate's score up to this
  /// A nearly parallel candidate above the best one wins if its score is at least this fraction.
  double upper_candidate_score = 0.33;
  double upper_candidate_strength = 0.13;  ///< ... and its step x separation at least this fraction
  double min_gradient = 4.0;        ///< weakest grid gradient that votes (grey levels per 8 px)
  double vote_saturation = 16.0;    ///< a gradient's vote is capped at this
  double inlier_tolerance_px = 3.0; ///< Tukey scale of the final fit
  double min_step = 6.0;            ///< weakest sky/ground step along the line (grey levels)
  double dark_level = 24.0;         ///< both sides darker than this: night, lens covered
  double min_coverage = 0.5;        ///< edge points on the line / positions searched
  double min_separation = 1.5;      ///< sky/ground step over the sides' spread (sigmas)
  /// A cell is smooth (sky-like) if its texture (mean |gradient| of 4-px cells, grey levels) is
  /// under this and under half the mean texture below the line.
  double max_sky_texture = 4.0;
  double min_sky_smooth_fraction = 0.5;   ///< smooth cells above the line, at least
  double min_smooth_margin = 0.15;        ///< ... and this much more often than below it
  /// Under this, a line is not believed (`low_confidence`). No right line of the forward corpus
  /// (3870 frames) scores under 0.35; a straight ridge taken across the sea beside it scored
  /// 0.300-0.314 (a trial's view, 15.7 degrees off), a cloud bank's horizon 0.338 at the least.
  double min_confidence = 0.33;
  /// A horizon is straight: the final fit's inlier RMS over this (full-frame px; twice this for a
  /// boundary seen in texture only, fitted on the 4-px grid) is a terrain skyline (a ridge, a dune
  /// crest) or a boundary on the ground, not the horizon.
  double max_rms_px = 2.5;
  /// ... and a boundary that wanders smoothly is not one either: an inlier RMS over
  /// wander_rms_px with residuals correlated from sample to sample (lag-one correlation over
  /// max_residual_correlation) is a treeline or a field edge smoothed by a lossy codec, which an
  /// edge seen through noise, as far off the line but at random, is not.
  double wander_rms_px = 2.0;
  double max_residual_correlation = 0.3;
  /// Below a horizon lies ground: smooth (sky-like) cells below the line more often than this are
  /// sky under an object (a cable, a bridge, a branch), not ground.
  double max_ground_smooth_fraction = 0.45;
  /// A winner refused as not straight or not the horizon: the next candidates by score are tried,
  /// and one counts only if straighter still (half max_rms_px), second choices being suspect.
  int fallback_candidates = 2;
  /// ... and only if the band just above it is within this many grey levels of the strip far
  /// above (the sky comes down to it, as under a cable; a road's edge has the road above it).
  double max_fallback_sky_step = 40.0;
};

enum class SkylineStatus {
  ok,
  bad_input,       ///< empty, not 8-bit grey/BGR, or too small for the grids
  dark,            ///< night or lens covered
  no_split,        ///< no straight edge in the support circle
  weak_edge,       ///< too few edge points along the best line: fog, featureless, all sky/ground
  low_contrast,    ///< the two sides' colours overlap
  sky_textured,    ///< the side above holds no smooth sky, or no more than below: ground or sky only
  low_confidence,
  not_straight,    ///< not a straight line (max_rms_px, wander_rms_px): a ridge, a crest, a field edge
  not_horizon      ///< sky below the line too (max_ground_smooth_fraction): a cable or a branch in the sky
};
const char* skylineStatusName(SkylineStatus s);

/// One judged candidate line (diagnostics).
struct SkylineCandidate {
  double roll_deg = 0.0, offset_px = 0.0;
  double votes = 0.0;        ///< Hough support
  double coverage = 0.0;     ///< edge points / positions along the line
  double step = 0.0;         ///< median sky-minus-ground step of the projection along the line
  double separation = 0.0;   ///< step over the sides' spread
  double sky_texture = 0.0, ground_texture = 0.0;  ///< over the bands either side
  double sky_grey = 0.0, ground_grey = 0.0, sky_blue = 0.0, ground_blue = 0.0;  ///< just either side
  double sky_spread = 0.0, ground_spread = 0.0;  ///< colour spread over the bands either side
  double ground_cue = 0.0;   ///< 0..1: just below rougher than the sky far above
  double rms_px = 0.0;
  double score = 0.0;
};

struct SkylineResult {
  bool valid = false;
  double roll_deg = 0.0;           ///< positive = right wing down = horizon's right end higher
  double horizon_offset_px = 0.0;  ///< signed distance from the image centre, + = below (nose up)
  double confidence = 0.0;         ///< 0..1
  SkylineStatus status = SkylineStatus::bad_input;
  // Diagnostics.
  int candidates = 0;              ///< candidate lines judged
  int edge_points = 0;             ///< sub-pixel edge points of the final fit
  int inliers = 0;                 ///< of those, within the Tukey scale of the line
  int samples = 0;                 ///< positions searched along the line
  double coverage = 0.0;           ///< inliers / samples
  double rms_px = 0.0;             ///< inlier residual RMS, full-frame px
  /// Lag-one correlation of the inlier residuals along the line: ~0 for a straight edge in noise,
  /// near 1 for a boundary that wanders (treeline crowns, a ridge).
  double residual_correlation = 0.0;
  double separation = 0.0;         ///< sky/ground step over the sides' spread, sigmas
  double sky_mean_grey = 0.0, ground_mean_grey = 0.0;
  double sky_texture = 0.0, ground_texture = 0.0;  ///< mean |gradient| on the 4-px grid
  double sky_smooth_fraction = 0.0;     ///< smooth cells above the line (support circle)
  double ground_smooth_fraction = 0.0;  ///< smooth cells below it
  double far_sky_grey = 0.0;            ///< mean grey of the strip farthest above the line (sky test)
  /// The line is a candidate near the prior given, the best one being elsewhere or refused.
  bool from_prior = false;
};

/// Where the caller expects the horizon (the tracked one, carried on by the visual gyro) and how
/// far from there a line may be to be it.
struct SkylinePrior {
  double roll_deg = 0.0, offset_px = 0.0;
  double roll_tolerance_deg = 0.0, offset_tolerance_px = 0.0;
  [[nodiscard]] bool admits(double line_roll_deg, double line_offset_px) const;
};

/// A coarse (8-px) grid cell: centre relative to the image centre, radial weight, mean features.
struct SkylineCell {
  float x, y, w, g, b, t;
};

struct HoughPeak {
  float votes;
  int phi_bin, rho_bin;
};

/// Buffers reused from frame to frame so a steady stream allocates nothing.
struct SkylineWorkspace {
  cv::Mat features_;  ///< float x4 (grey, blueness, log texture, 0), 4-px grid
  std::vector<SkylineCell> cells_;
  std::vector<int> cell_rows_;             ///< index of each coarse row's first cell in cells_, and the end
  cv::Mat sums_;                           ///< one fine row's per-cell channel sums
  cv::Mat grey_, blue_, texture_, log_texture_;  ///< float, 4-px grid
  cv::Mat coarse_grey_, coarse_blue_, coarse_texture_, coarse_log_texture_;  ///< float, 8-px grid
  std::vector<float> hough_;
  std::vector<float> votes_;  ///< one coarse row's votes per channel (0: none)
  std::vector<int> bins_;     ///< ... and the orientation bins they centre on
  std::vector<float> lead_row_;    ///< one coarse row's leading vote per channel and cell (0: none)
  std::vector<float> lead_votes_;  ///< one coarse row's votes, channels sharing a bin added
  std::vector<int> lead_bins_, lead_cells_;  ///< ... their orientation bins and cells
  /// The geometry (image size, field, support circle, roll range) that coarse_x_, coarse_y_,
  /// coarse_w_, the cells' positions, sin_, cos_ and hough_xs_ were made for.
  std::array<double, 10> geometry_key_{};
  std::vector<float> coarse_x_, coarse_y_, coarse_w_;  ///< coarse cell centres from the image centre, radial weights
  std::vector<int> cell_index_;                        ///< coarse index of each of cells_
  std::vector<float> hough_xs_;                        ///< x sin(phi) per coarse column and Hough orientation
  std::vector<float> hough_yc_;                        ///< y cos(phi) of one coarse row
  std::vector<HoughPeak> peaks_;
  std::vector<float> sin_, cos_;
  std::vector<SkylineCandidate> candidates_;
  std::vector<float> profiles_;
  std::vector<cv::Point3d> foot_;          ///< positions along a line and their radial weight
  std::vector<cv::Point2d> points_;
  std::vector<double> weights_, strengths_, residuals_;
  std::vector<cv::Point2d> along_;  ///< the final fit's inliers: position along the line, residual
};

/// Finds the sky/ground boundary and fits a line to it. `image` is 8-bit grey or BGR: a whole
/// frame (row_scale 1) or one field (row_scale 2). Results are in full-frame pixel geometry.
SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& workspace);

/// The same with a prior (or none: the same result): where the best line is not valid or not
/// where `prior` admits, the valid candidate it admits, best score first, if there is one
/// (`from_prior`); else the line found without it. The candidates are the same either way: a
/// prior chooses among them, it never makes a line.
SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& workspace,
                            const SkylinePrior* prior);

}  // namespace monoalt::vision
