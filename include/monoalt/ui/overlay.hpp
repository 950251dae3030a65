// Overlays for the operator view and the replay overlay video: the detected skyline on a forward
// frame, and the downward block vectors in the colours of the paper's figure 7.
#pragma once

#include <string>

#include <opencv2/core.hpp>

#include "monoalt/vision/motion_field.hpp"
#include "monoalt/vision/skyline.hpp"

namespace monoalt::ui {

/// Colours (BGR) of the downward overlay, after the paper's figure 7.
namespace overlay_colour {
inline const cv::Scalar kDirection{40, 200, 40};      ///< vectors along theta_max: green
inline const cv::Scalar kTrusted{170, 240, 170};      ///< other trusted vectors: light green
inline const cv::Scalar kRejected{40, 40, 230};       ///< matched but not trusted: red
inline const cv::Scalar kFeatureless{120, 120, 120};  ///< too few edge points: grey
inline const cv::Scalar kHorizon{0, 220, 255};        ///< detected skyline: yellow
inline const cv::Scalar kNoHorizon{40, 40, 230};
}  // namespace overlay_colour

/// Any 8-bit frame (grey, BGR, YUYV) as a BGR copy to draw on.
cv::Mat toBgr(const cv::Mat& frame);

/// Draws the skyline line across `bgr` (full-frame geometry, as SkylineResult reports it) with
/// roll, offset and confidence; an invalid result is drawn as a status banner only.
/// `principal_point_px` is the image point the offset is measured from (the centre by default).
void drawSkyline(cv::Mat& bgr, const vision::SkylineResult& result, cv::Point2d principal_point_px);

/// Draws every block of `motion` on `bgr`: its outline by status and, for matched blocks, the
/// motion vector (u, v) from the block centre, scaled by `vector_scale` for visibility.
/// `row_scale` maps grid rows to frame rows (2 for a field); the block centres are in frame pixels.
void drawMotionField(cv::Mat& bgr, const vision::MotionField& motion, int row_scale, double vector_scale = 2.0);

/// One line of text with a dark backing, for captions and the HUD.
void drawLabel(cv::Mat& bgr, const std::string& text, cv::Point origin, const cv::Scalar& colour, double scale = 0.5);

}  // namespace monoalt::ui
