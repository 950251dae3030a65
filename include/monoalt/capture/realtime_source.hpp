// Plays a recorded video at its recorded frame rate, so the whole daemon runs on any machine
// without capture cards. Frames keep their recorded UTC: the daemon's clock is the playback
// clock, so GPS fixes from the same session (gpsfake) and the frames stay on one time base and
// the pipeline sees exactly what replay sees.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <stop_token>

#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

/// The session's time: recorded UTC advancing with the steady clock from the moment of start.
/// Shared by the streams of one bundle so that they stay in step as they were recorded.
class PlaybackClock {
public:
  /// `start_utc_s` is the recorded time that plays at the moment of construction.
  explicit PlaybackClock(double start_utc_s);
  [[nodiscard]] double nowUtc() const;
  /// Sleeps until the playback time reaches `utc_s`; false if stopped first.
  bool sleepUntil(double utc_s, const std::stop_token& stop) const;

private:
  std::chrono::steady_clock::time_point start_;
  double start_utc_s_;
};

class RealtimeFileSource final : public FrameSource {
public:
  /// Opens the video and frames CSV (CaptureError as VideoFileSource) and decodes ahead on its
  /// own thread. Each frame is delivered when `clock` reaches its recorded UTC.
  RealtimeFileSource(const std::string& video_path, const std::string& frames_csv_path,
                     std::shared_ptr<const PlaybackClock> clock, std::stop_token stop);
  ~RealtimeFileSource() override;
  /// False at the end of the file or once stopped.
  bool next(core::Frame& frame) override;
  [[nodiscard]] std::string describe() const override { return description_; }

private:
  std::unique_ptr<FrameSource> inner_;
  std::string description_;
  std::shared_ptr<const PlaybackClock> clock_;
  std::stop_token stop_;
};

}  // namespace monoalt::capture
