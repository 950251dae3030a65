// Interlacing and field order of a recording, found from its motion (for `monoalt import`).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::capture {

enum class VideoFieldOrder {
  unknown,       ///< too little motion to tell (a scene that does not move)
  progressive,   ///< both fields of a frame exposed at once
  top_first,     ///< the even rows exposed first (NTSC DV, most capture cards)
  bottom_first,  ///< the odd rows exposed first
};

/// "unknown", "progressive", "top first", "bottom first".
const char* videoFieldOrderName(VideoFieldOrder order);

struct FieldOrderEstimate {
  VideoFieldOrder order = VideoFieldOrder::unknown;
  int pairs_used = 0;  ///< consecutive frames that moved enough to count
  /// Median over those pairs of |shift top(n) -> bottom(n)| / |shift bottom(n) -> top(n+1)|:
  /// 1 when the top field is first (the fields are evenly spaced in time), 1/3 when the bottom
  /// one is, 0 for progressive video. NaN when no pair counts.
  double ratio = 0.0;
};

/// Finds the field order from consecutive frames (8UC1 grey or 8UC3 BGR, one size) of a moving
/// scene: the shift between the two fields of a frame against the shift from the second field to
/// the next frame's first. A pair counts when the scene moves at least `min_motion_px` field pixels
/// between them. Pure: the same frames give the same answer.
FieldOrderEstimate estimateFieldOrder(const std::vector<cv::Mat>& frames, double min_motion_px = 1.0);

}  // namespace monoalt::capture
