// Field extraction: a strided view of one field's rows, converted to grey in a single pass.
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
  // One field is every other row: a header with twice the row stride, no copy.
  const cv::Mat field(rows, frame.cols, frame.type(), const_cast<std::uint8_t*>(frame.ptr<std::uint8_t>(first)),
                      frame.step[0] * static_cast<std::size_t>(step));
  switch (frame.channels()) {
    case 1:
      field.copyTo(out);
      break;
    case 2:  // YUYV: Y is every even byte
      out.create(rows, frame.cols, CV_8UC1);
      for (int r = 0; r < rows; ++r) {
        const std::uint8_t* src = field.ptr<std::uint8_t>(r);
        std::uint8_t* dst = out.ptr<std::uint8_t>(r);
        for (int c = 0; c < frame.cols; ++c) dst[c] = src[2 * c];
      }
      break;
    default:  // BGR: ITU-R BT.601 luma, OpenCV's vectorised fixed-point conversion
      cv::cvtColor(field, out, cv::COLOR_BGR2GRAY);
      break;
  }
}

}  // namespace monoalt::vision
