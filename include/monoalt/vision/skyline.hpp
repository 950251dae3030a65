// Skyline (horizon) detection on a forward frame (SPEC section 4): roll, horizon offset, confidence.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

struct SkylineParams {
  /// Full-frame pixel rows per input row: 2 for one field of an interlaced frame, 1 for a frame.
  int row_scale = 1;
  /// Full-frame row of input row 0 (1 for the bottom field), so offsets stay exact per field.
  double row_offset_px = 0.0;
  /// Cell of the refinement grid, full-frame pixels (640x480 -> 160x120).
  int fine_cell_px = 4;
  /// Fine cells per coarse cell of the region search (160x120 -> 32x24).
  int coarse_factor = 5;
  double max_roll_deg = 60.0;          ///< region search range; the flight envelope is +-45
  double coarse_step_deg = 5.0;        ///< region search angle step; the edge fit does the rest
  double min_side_fraction = 0.04;     ///< either side of a candidate line holds at least this
  int search_band_cells = 10;          ///< first edge search, +- fine cells across the coarse line
  int refine_band_cells = 3;           ///< second edge search, +- fine cells across the first fit
  double inlier_tolerance_px = 6.0;    ///< edge point within this of the line (full-frame px)
  double min_step = 8.0;               ///< weakest sky/ground edge, grey levels of the projection
  double dark_level = 24.0;            ///< both sides darker than this (grey levels): night, covered
  double min_coverage = 0.45;          ///< inlier edge points / positions sampled along the line
  double min_separation = 1.5;         ///< Fisher separation (sigmas) of sky and ground colours
  double max_sky_texture_ratio = 0.8;  ///< sky side must be smoother than ground side by this
  double min_confidence = 0.3;
};

enum class SkylineStatus {
  ok,
  bad_input,       ///< empty, not 8-bit grey/BGR, or too small for the grids
  dark,            ///< night or lens covered
  no_split,        ///< no line leaves enough image on both sides
  weak_edge,       ///< too few edge points along the best split: fog, featureless, all sky/ground
  low_contrast,    ///< the two sides' colours overlap
  sky_textured,    ///< the "sky" side is as textured as the ground: ground-only view
  low_confidence
};
const char* skylineStatusName(SkylineStatus s);

struct SkylineResult {
  bool valid = false;
  double roll_deg = 0.0;           ///< positive = right wing down = horizon's right end higher
  double horizon_offset_px = 0.0;  ///< signed distance from the image centre, + = below (nose up)
  double confidence = 0.0;         ///< 0..1
  SkylineStatus status = SkylineStatus::bad_input;
  // Diagnostics.
  double coarse_roll_deg = 0.0;    ///< region search result
  double coarse_offset_px = 0.0;
  int edge_points = 0;             ///< accepted edge points in the final search
  int inliers = 0;                 ///< of those, within inlier_tolerance_px of the line
  int samples = 0;                 ///< positions searched along the line
  double coverage = 0.0;           ///< inliers / samples
  double rms_px = 0.0;             ///< inlier residual RMS, full-frame px
  double separation = 0.0;         ///< Fisher separation of the two sides, sigmas
  double sky_fraction = 0.0;       ///< image area above the line
  double sky_mean_grey = 0.0, ground_mean_grey = 0.0;
  double sky_texture = 0.0, ground_texture = 0.0;  ///< mean |gradient| on the fine grid
};

/// Buffers reused from frame to frame so a steady stream allocates nothing.
struct SkylineWorkspace {
  cv::Mat fine_;                        ///< input averaged onto the fine grid
  cv::Mat grey_, blue_, texture_, projection_;  ///< float, fine grid
  std::vector<float> cell_x_, cell_y_, cell_features_, cell_moments_, bins_;
  std::vector<cv::Point2d> points_;
  std::vector<double> weights_, fit_weights_;
};

/// Finds the sky/ground boundary and fits a line to it. `image` is 8-bit grey or BGR: a whole
/// frame (row_scale 1) or one field (row_scale 2). Results are in full-frame pixel geometry.
SkylineResult detectSkyline(const cv::Mat& image, const SkylineParams& params, SkylineWorkspace& workspace);

}  // namespace monoalt::vision
