// What the daemon's threads count and `ctl status` reads: the alarms, each stream's counters and latencies.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <spdlog/spdlog.h>

#include "monoalt/capture/open_frame_source.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/runtime/daemon.hpp"
#include "monoalt/runtime/daemon_queues.hpp"

namespace monoalt::runtime {

using Clock = std::chrono::steady_clock;

// Frames waiting between capture and pipeline: 4 frames (133 ms) ride out a scheduling hiccup
// on a busy laptop; a pipeline further behind than that should skip to newer frames.
constexpr std::size_t kFrameQueueDepth = 4;
constexpr std::size_t kLatencySamples = 20000;

inline double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

struct TimedFrame {
  core::Frame frame;
  Clock::time_point arrival;
};

/// Active alarms by key, logged when raised and cleared.
class Alarms {
 public:
  void raise(const std::string& key, const std::string& text, double utc_s) {
    std::lock_guard lock(mutex_);
    auto it = active_.find(key);
    if (it != active_.end() && it->second == text) return;
    active_[key] = text;
    spdlog::error("ALARM {}: {} (utc {:.3f})", key, text, utc_s);
  }
  void clear(const std::string& key, double utc_s) {
    std::lock_guard lock(mutex_);
    if (active_.erase(key) > 0) spdlog::info("alarm cleared {} (utc {:.3f})", key, utc_s);
  }
  [[nodiscard]] std::vector<std::string> list() const {
    std::lock_guard lock(mutex_);
    std::vector<std::string> out;
    for (const auto& [k, v] : active_) out.push_back(k + ": " + v);
    return out;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::string, std::string> active_;
};

/// Per-stream counters and the latency window, shared by capture, pipeline and control threads.
struct StreamState {
  std::string name;
  bool enabled = false;
  capture::CaptureConfig config;
  DropOldestQueue<TimedFrame> queue{kFrameQueueDepth};
  std::mutex mutex;
  std::string source = "none";
  bool up = false;
  std::uint64_t frames = 0;
  std::deque<Clock::time_point> recent;  // arrivals in the last second
  std::deque<double> latency_ms;
  bool ended = false;
  bool open = false;             ///< a source is open and being read
  Clock::time_point last_frame;  ///< the last frame's arrival, or the source's opening
  bool stalled = false;          ///< its stall alarm is raised
  int next_index = 0;            ///< the capture thread's: frames numbered as the recording numbers them

  void arrived(Clock::time_point t) {
    std::lock_guard lock(mutex);
    ++frames;
    up = true;
    last_frame = t;
    stalled = false;
    recent.push_back(t);
    while (!recent.empty() && t - recent.front() > std::chrono::seconds(1)) recent.pop_front();
  }
  void latency(double ms) {
    std::lock_guard lock(mutex);
    latency_ms.push_back(ms);
    if (latency_ms.size() > kLatencySamples) latency_ms.pop_front();
  }
  StreamStatus status();
};

/// A number as the status text prints it: 3 decimals, or "nan".
std::string fmt3(double v);

}  // namespace monoalt::runtime
