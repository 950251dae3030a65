// Field extraction: picks one field's rows and converts to grey in a single pass.
#include "monoalt/vision/field.hpp"

#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace monoalt::vision {

void extractField(const cv::Mat& frame, const FieldParams& params, cv::Mat& out) {
  if (frame.empty() || frame.depth() != CV_8U || frame.channels() > 3) {
    throw std::invalid_argument("extractField: expected an 8-bit grey, BGR or YUYV frame");
  }
  const int step = rowScale(params);
  const int first = rowOffset(params);
  const int rows = (frame.rows - first + step - 1) / step;
  out.create(rows, frame.cols, CV_8UC1);
  for (int r = 0; r < rows; ++r) {
    const std::uint8_t* src = frame.ptr<std::uint8_t>(first + r * step);
    std::uint8_t* dst = out.ptr<std::uint8_t>(r);
    switch (frame.channels()) {
      case 1:
        std::copy(src, src + frame.cols, dst);
        break;
      case 2:  // YUYV: Y is every even byte
        for (int c = 0; c < frame.cols; ++c) dst[c] = src[2 * c];
        break;
      default:  // BGR, ITU-R BT.601 luma as cv::cvtColor does it (fixed point, rounded)
        for (int c = 0; c < frame.cols; ++c) {
          const std::uint8_t* p = src + 3 * c;
          dst[c] = static_cast<std::uint8_t>((p[0] * 1868 + p[1] * 9617 + p[2] * 4899 + 8192) >> 14);
        }
        break;
    }
  }
}

}  // namespace monoalt::vision
