// Real-time playback of a recorded stream, paced by a shared playback clock.
#include "monoalt/capture/realtime_source.hpp"

#include <thread>

#include "monoalt/capture/prefetch_source.hpp"

namespace monoalt::capture {

PlaybackClock::PlaybackClock(double start_utc_s) : start_(std::chrono::steady_clock::now()), start_utc_s_(start_utc_s) {}

double PlaybackClock::nowUtc() const {
  return start_utc_s_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

bool PlaybackClock::sleepUntil(double utc_s, const std::stop_token& stop) const {
  const auto due = start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                std::chrono::duration<double>(utc_s - start_utc_s_));
  // Short slices so a stop request is seen within 20 ms even before a long gap in the recording.
  while (!stop.stop_requested()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= due) return true;
    std::this_thread::sleep_for(std::min<std::chrono::steady_clock::duration>(due - now, std::chrono::milliseconds(20)));
  }
  return false;
}

RealtimeFileSource::RealtimeFileSource(const std::string& video_path, const std::string& frames_csv_path,
                                       std::shared_ptr<const PlaybackClock> clock, std::stop_token stop)
    : clock_(std::move(clock)), stop_(std::move(stop)) {
  auto file = std::make_unique<VideoFileSource>(video_path, frames_csv_path);
  description_ = "file:" + video_path + " (real time)";
  // Decoding ahead keeps the codec's time out of the frame's arrival time.
  inner_ = std::make_unique<PrefetchSource>(std::move(file), 3);
}

RealtimeFileSource::~RealtimeFileSource() = default;

bool RealtimeFileSource::next(core::Frame& frame) {
  if (stop_.stop_requested()) return false;
  if (!inner_->next(frame)) return false;
  return clock_->sleepUntil(frame.utc_s, stop_);
}

}  // namespace monoalt::capture
