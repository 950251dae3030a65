// V4L2 capture card: memory-mapped streaming, the driver's per-buffer timestamps turned into UTC,
// YUYV or grey frames, the field order the driver reports.
#pragma once

#include <memory>
#include <string>

#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

struct V4l2Params {
  std::string device = "/dev/video0";
  int input = 0;                ///< VIDIOC_S_INPUT (composite 0, S-video 1 on most cards)
  int width = 640;
  int height = 480;
  PixelFormat pixel_format = PixelFormat::yuyv;
  int buffers = 4;              ///< mmap buffers requested
  double frame_timeout_s = 1.0; ///< no frame for this long: CaptureError (unplugged, no signal)
};

/// Field order as the driver reports it (v4l2_field).
enum class FieldOrder { progressive, interlaced_top_first, interlaced_bottom_first, interlaced_unknown, other };
const char* fieldOrderName(FieldOrder f);

/// Frames are 8UC2 YUYV or 8UC1 grey, copied out of the driver's buffer; utc_s is the exposure
/// start of the top field (a driver's end-of-frame timestamp is moved back by one frame period,
/// a bottom-first order forward by one field period).
class V4l2Source final : public FrameSource {
public:
  /// Opens and starts streaming; throws CaptureError "<device>: ..." for a missing, busy or
  /// non-V4L2 device, or one that refuses the input, size or pixel format.
  explicit V4l2Source(const V4l2Params& params);
  ~V4l2Source() override;
  /// Waits up to frame_timeout_s; throws CaptureError on a timeout or a driver error.
  bool next(core::Frame& frame) override;
  [[nodiscard]] std::string describe() const override;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace monoalt::capture
