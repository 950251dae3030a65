// Frame: one captured video frame with its timestamp first.
#pragma once

#include <opencv2/core.hpp>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::core {

struct Frame {
  double utc_s = kNaN;  ///< exposure time of the first (top) field, UTC seconds
  int index = -1;       ///< frame number in its stream
  cv::Mat image;        ///< 8UC3 BGR, 8UC1 grey or 8UC2 YUYV
};

}  // namespace monoalt::core
