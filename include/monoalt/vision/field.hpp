// Field extraction / de-interlace (SPEC section 3 step 1): one field of an interlaced frame, grey.
#pragma once

#include <opencv2/core.hpp>

namespace monoalt::vision {

enum class FieldParity { top, bottom };  ///< top = even rows, the first field in time

struct FieldParams {
  bool interlaced = true;
  FieldParity field = FieldParity::top;
};

/// Rows of the matching grid per full-frame pixel row: 2 for a field, 1 for progressive video.
inline int rowScale(const FieldParams& p) { return p.interlaced ? 2 : 1; }
/// Frame row of grid row 0 (1 for the bottom field).
inline int rowOffset(const FieldParams& p) { return p.interlaced && p.field == FieldParity::bottom ? 1 : 0; }

/// Grey 8-bit image on the matching grid: one field (height/2 rows) when interlaced, else the
/// whole frame. Accepts 8UC1 grey, 8UC3 BGR, 8UC2 YUYV (Y taken straight). `out` is reused.
/// Throws std::invalid_argument on any other type.
void extractField(const cv::Mat& frame, const FieldParams& params, cv::Mat& out);

}  // namespace monoalt::vision
