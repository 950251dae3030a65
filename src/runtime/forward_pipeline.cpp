// Forward pipeline: one field of each forward frame, in colour where the camera gives colour.
#include "monoalt/runtime/forward_pipeline.hpp"

#include <cmath>

#include "monoalt/core/time.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::runtime {

std::optional<vision::AttitudeFix> skylineAttitude(const SkylineSample& s, double forward_focal_length_px) {
  if (!s.result.valid) return std::nullopt;
  constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;
  return vision::AttitudeFix{s.field_utc_s, s.result.roll_deg,
                             std::atan(s.result.horizon_offset_px / forward_focal_length_px) * kRadToDeg};
}

ForwardPipeline::ForwardPipeline(const Settings& settings) : params_(settings.skyline) {
  field_.interlaced = settings.forward.interlaced;
  field_.field = settings.forward.field;
  params_.row_scale = vision::rowScale(field_);
  params_.row_offset_px = vision::rowOffset(field_);
}

double ForwardPipeline::fieldTime(double frame_utc_s) const {
  return frame_utc_s + (vision::rowOffset(field_) == 1 ? core::kNtscFieldPeriod_s : 0.0);
}

SkylineSample ForwardPipeline::process(const core::Frame& frame) {
  SkylineSample s;
  s.frame = frame.index;
  s.utc_s = frame.utc_s;
  s.field_utc_s = fieldTime(frame.utc_s);
  const cv::Mat& image = frame.image;
  if (image.type() == CV_8UC2) {
    // YUYV: the skyline works on the luma alone, which extractField takes straight.
    vision::extractField(image, field_, grey_);
    s.result = vision::detectSkyline(grey_, params_, workspace_);
  } else if (params_.row_scale == 2 && image.rows >= 2) {
    // One field as a strided view (every other row): no copy, colour kept for the sky test.
    const int offset = static_cast<int>(params_.row_offset_px);
    const cv::Mat field(image.rows / 2, image.cols, image.type(), const_cast<uchar*>(image.ptr(offset)),
                        2 * image.step[0]);
    s.result = vision::detectSkyline(field, params_, workspace_);
  } else {
    s.result = vision::detectSkyline(image, params_, workspace_);
  }
  return s;
}

}  // namespace monoalt::runtime
