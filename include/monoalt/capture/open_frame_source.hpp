// openFrameSource: the camera stream a CaptureConfig names (a V4L2 card, or a recorded video played
// in real time), picked here so that callers need neither backend's header.
#pragma once

#include <limits>
#include <memory>
#include <stop_token>
#include <string>

#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

class PlaybackClock;

enum class SourceKind {
  v4l2,  ///< a capture card
  file,  ///< a recorded video with its frames CSV, each frame delivered at its recorded time
  none,  ///< no camera on this stream
};

/// One camera stream (settings `capture.down.*` / `capture.forward.*`, size from `down.*`).
struct CaptureConfig {
  SourceKind kind = SourceKind::v4l2;
  std::string device = "/dev/video0";  ///< v4l2: the device node
  int input = 0;                       ///< v4l2: VIDIOC_S_INPUT index (composite 0 on most cards)
  PixelFormat pixel_format = PixelFormat::yuyv;  ///< v4l2
  int width = 640;                     ///< v4l2: frame size asked of the driver, pixels
  int height = 480;
  std::string video;                   ///< file: the video
  std::string frames_csv;              ///< file: its frames CSV (header "frame,utc")
  /// file: frames recorded before this time are passed over, so that a source reopened after a
  /// fault starts at the present, as a camera that comes back does (not with a burst of the
  /// frames of its outage).
  double play_from_utc_s = -std::numeric_limits<double>::infinity();
};

/// Opens the stream. A file plays on `clock` (the recorded time line its streams share) and ends
/// early once `stop` is requested. Throws CaptureError, one line naming the device or file: a
/// device or file that cannot be opened, `none`, or a file without a clock.
std::unique_ptr<FrameSource> openFrameSource(const CaptureConfig& config,
                                             std::shared_ptr<const PlaybackClock> clock = nullptr,
                                             std::stop_token stop = {});

}  // namespace monoalt::capture
