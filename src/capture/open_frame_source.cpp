// The capture factory: a CaptureConfig to its backend (V4L2 card, real-time file playback).
#include "monoalt/capture/open_frame_source.hpp"

#include "monoalt/capture/realtime_source.hpp"
#include "monoalt/capture/v4l2_source.hpp"

namespace monoalt::capture {

std::unique_ptr<FrameSource> openFrameSource(const CaptureConfig& config, std::shared_ptr<const PlaybackClock> clock,
                                             std::stop_token stop) {
  switch (config.kind) {
    case SourceKind::file:
      if (!clock) throw CaptureError("file:" + config.video + ": a file source needs a playback clock");
      return std::make_unique<RealtimeFileSource>(config.video, config.frames_csv, std::move(clock), std::move(stop),
                                                  config.play_from_utc_s);
    case SourceKind::v4l2: {
      V4l2Params p;
      p.device = config.device;
      p.input = config.input;
      p.width = config.width;
      p.height = config.height;
      p.pixel_format = config.pixel_format;
      return std::make_unique<V4l2Source>(p);
    }
    case SourceKind::none: break;
  }
  throw CaptureError("capture source none: no camera to open");
}

}  // namespace monoalt::capture
