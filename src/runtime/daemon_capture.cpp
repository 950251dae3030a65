// The daemon's capture and pipeline threads: frames read (reopened after a fault), queued, into the session.
#include <algorithm>
#include <chrono>
#include <limits>
#include <thread>

#include "daemon_impl.hpp"

namespace monoalt::runtime {
namespace {

// A device that failed is tried again this often.
constexpr double kReopen_s = 1.0;

}  // namespace

/// `reopen`: after a fault, a file source starts at the present (a camera coming back).
std::unique_ptr<capture::FrameSource> Daemon::Impl::openSource(StreamState& st, const std::stop_token& stop,
                                                               bool reopen) {
  capture::CaptureConfig config = st.config;
  if (reopen) config.play_from_utc_s = now();
  auto src = capture::openFrameSource(config, playback, stop);
  if (st.config.kind == capture::SourceKind::v4l2) spdlog::info("{}: {}", st.name, src->describe());
  return src;
}

/// Reads one opened source until it ends (true) or stops; a fault propagates.
bool Daemon::Impl::readSource(StreamState& st, capture::FrameSource& source, double& last_utc, std::size_t& stale,
                              const std::stop_token& stop) {
  const std::string key = st.name + " camera";
  for (;;) {
    core::Frame frame;  // a fresh image per frame: queue, recorder and view share it
    if (!source.next(frame)) return !stop.stop_requested();
    if (!(frame.utc_s > last_utc)) {
      if (stale++ == 0) {
        spdlog::warn("{}: frame {} at utc {:.6f} is not after the last one ({:.6f}): skipped", st.name, frame.index,
                     frame.utc_s, last_utc);
      }
      continue;
    }
    last_utc = frame.utc_s;
    // Numbered as received (and recorded), whatever the source skipped: live/altitude.csv's frame
    // is the recording's.
    frame.index = st.next_index++;
    const auto arrival = Clock::now();
    st.arrived(arrival);
    alarms.clear(key, frame.utc_s);
    if (recorder) recorder->pushFrame(st.name, frame, st.name == "down");
    const std::uint64_t drops_before = st.queue.dropped();
    st.queue.push({frame, arrival});
    if (st.queue.dropped() != drops_before) {
      spdlog::warn("{}: pipeline behind, oldest queued frame dropped (at frame {}, utc {:.6f})", st.name, frame.index,
                   frame.utc_s);
    }
  }
}

void Daemon::Impl::captureLoop(StreamState& st, const std::stop_token& stop) {
  const std::string key = st.name + " camera";
  // Across reopens: a stream's times only move on (a file source reopened after a fault starts at
  // the present, passing over what it missed; a bundle must not go back in time either way).
  double last_utc = -std::numeric_limits<double>::infinity();
  std::size_t stale = 0;
  for (bool reopen = false; !stop.stop_requested(); reopen = true) {
    std::unique_ptr<capture::FrameSource> source;
    try {
      source = openSource(st, stop, reopen);
      {
        std::lock_guard lock(st.mutex);
        st.source = source->describe();
        st.open = true;
        st.last_frame = Clock::now();
        st.stalled = false;
      }
      if (!readSource(st, *source, last_utc, stale, stop)) return;
      // A file source's regular end: the flight is over, the camera stays silent.
      {
        std::lock_guard lock(st.mutex);
        st.ended = true;
        st.up = false;
        st.open = false;
      }
      st.queue.close();
      alarms.raise(key, source->describe() + ": end of the recorded video", now());
      return;
    } catch (const capture::CaptureError& e) {
      {
        std::lock_guard lock(st.mutex);
        st.up = false;
        st.open = false;
      }
      alarms.raise(key, std::string(e.what()) + "; retrying every 1 s", now());
    } catch (const std::exception& e) {
      {
        std::lock_guard lock(st.mutex);
        st.open = false;
      }
      alarms.raise(key, e.what(), now());
    }
    source.reset();
    const auto until =
        Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(kReopen_s));
    while (!stop.stop_requested() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

/// An open source that has said nothing for capture.stall_alarm_s (a stalled card or file,
/// a decoder that hangs): its camera alarm, shown DOWN, as a lost camera. The session then has
/// no frames, so the failsafe follows as for a lost camera; the next frame clears the alarm.
void Daemon::Impl::checkStall(StreamState& st, double utc_s) {
  const double limit_s = settings().live.stall_alarm_s;
  if (!st.enabled || limit_s <= 0) return;
  // A playback clock waiting for the GPS's first fix holds every frame back: no stall before it starts.
  Clock::time_point since{};
  if (playback) {
    const auto started_at = playback->startedAt();
    if (!started_at) return;
    since = *started_at;
  }
  std::string source;
  {
    std::lock_guard lock(st.mutex);
    since = std::max(since, st.last_frame);
    if (!st.open || st.ended || st.stalled || seconds(Clock::now() - since) <= limit_s) return;
    st.stalled = true;
    st.up = false;
    source = st.source;
  }
  alarms.raise(st.name + " camera", source + ": no frame for more than " + fmt3(limit_s) + " s (capture.stall_alarm_s)",
               utc_s);
}

void Daemon::Impl::downLoop(const std::stop_token& stop) {
  while (auto item = down.queue.pop(stop)) {
    std::lock_guard lock(mutex);
    down_arrivals.push_back(item->arrival);
    session->onDownFrame(item->frame);
  }
}

void Daemon::Impl::forwardLoop(const std::stop_token& stop) {
  while (auto item = forward.queue.pop(stop)) {
    std::lock_guard lock(mutex);
    forward_arrival = item->arrival;
    session->onForwardFrame(item->frame);
  }
  if (stop.stop_requested()) return;
  // The recorded forward video ended: downward frames no longer wait for it.
  std::lock_guard lock(mutex);
  session->forwardEnded();
}

}  // namespace monoalt::runtime
