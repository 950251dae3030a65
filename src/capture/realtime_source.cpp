// Real-time playback of a recorded stream, paced by a shared playback clock.
#include "monoalt/capture/realtime_source.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

#include "monoalt/capture/prefetch_source.hpp"

namespace monoalt::capture {

using SteadyClock = std::chrono::steady_clock;

PlaybackClock::PlaybackClock(double start_utc_s, Start start, double end_utc_s)
    : floor_utc_s_(start_utc_s),
      end_utc_s_(end_utc_s),
      follows_(start == Start::at_first_fix),
      fixed_(start == Start::now),
      run_at_(SteadyClock::now()),
      anchor_(run_at_),
      anchor_utc_s_(start_utc_s),
      passed_over_utc_s_(-std::numeric_limits<double>::infinity()) {}

double PlaybackClock::nowLocked(SteadyClock::time_point t) const {
  if (!fixed_) return floor_utc_s_;
  const double dt_s = std::chrono::duration<double>(t - anchor_).count();
  const double slewed_s = std::clamp(dt_s, 0.0, slew_s_);
  return std::max(floor_utc_s_, anchor_utc_s_ + rate_ * slewed_s + (dt_s - slewed_s));
}

bool PlaybackClock::runningLocked(SteadyClock::time_point t) const { return fixed_ && t >= run_at_; }

double PlaybackClock::nowUtc() const {
  std::lock_guard lock(mutex_);
  return nowLocked(SteadyClock::now());
}

bool PlaybackClock::started() const {
  std::lock_guard lock(mutex_);
  return runningLocked(SteadyClock::now());
}

std::optional<SteadyClock::time_point> PlaybackClock::startedAt() const {
  std::lock_guard lock(mutex_);
  if (!runningLocked(SteadyClock::now())) return std::nullopt;
  return run_at_;
}

double PlaybackClock::passedOverUntilUtc() const {
  std::lock_guard lock(mutex_);
  return passed_over_utc_s_;
}

PlaybackClock::Followed PlaybackClock::follow(double fix_utc_s) {
  const auto t = SteadyClock::now();
  std::lock_guard lock(mutex_);
  if (!follows_) return Followed::fixed;
  if (!std::isfinite(fix_utc_s) || fix_utc_s < floor_utc_s_ - kMaxLead_s || fix_utc_s > end_utc_s_) {
    return Followed::outside;
  }
  const double now_utc_s = nowLocked(t);
  const bool first = !fixed_;
  auto runFrom = [&](double utc_s) {
    anchor_ = t;
    anchor_utc_s_ = utc_s;
    rate_ = 1.0;
    slew_s_ = 0.0;
  };
  if (first || (now_utc_s <= floor_utc_s_ && fix_utc_s <= floor_utc_s_)) {
    // Not yet at the first frame: hold there until the GPS reaches it.
    fixed_ = true;
    runFrom(fix_utc_s);
    run_at_ = t + std::chrono::duration_cast<SteadyClock::duration>(
                      std::chrono::duration<double>(std::max(0.0, floor_utc_s_ - fix_utc_s)));
    if (first) passed_over_utc_s_ = std::max(floor_utc_s_, fix_utc_s);  // no frame before the first fix
    return first ? Followed::started : Followed::slowed;
  }
  const double ahead_s = fix_utc_s - now_utc_s;
  if (ahead_s > 0.0) {
    runFrom(fix_utc_s);
    if (ahead_s > kPassOver_s) passed_over_utc_s_ = fix_utc_s;
    return Followed::stepped;
  }
  anchor_ = t;
  anchor_utc_s_ = now_utc_s;
  rate_ = std::max(kMinRate, 1.0 + ahead_s / kSlewTau_s);
  slew_s_ = kSlew_s;
  return Followed::slowed;
}

bool PlaybackClock::sleepUntil(double utc_s, const std::stop_token& stop) const {
  // Short slices so a stop request (or a step of the clock) is seen within 20 ms, even before a
  // long gap in the recording or while the clock waits for its first fix.
  while (!stop.stop_requested()) {
    double left_s = 0.02;
    {
      std::lock_guard lock(mutex_);
      const auto now = SteadyClock::now();
      if (runningLocked(now)) {
        left_s = utc_s - nowLocked(now);
        if (left_s <= 0.0) return true;
      }
    }
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(left_s, 0.02)));
  }
  return false;
}

RealtimeFileSource::RealtimeFileSource(const std::string& video_path, const std::string& frames_csv_path,
                                       std::shared_ptr<const PlaybackClock> clock, std::stop_token stop,
                                       double play_from_utc_s)
    : clock_(std::move(clock)), stop_(std::move(stop)), play_from_utc_s_(play_from_utc_s) {
  auto file = std::make_unique<VideoFileSource>(video_path, frames_csv_path);
  description_ = "file:" + video_path + " (real time)";
  // Decoding ahead keeps the codec's time out of the frame's arrival time.
  inner_ = std::make_unique<PrefetchSource>(std::move(file), 3);
}

RealtimeFileSource::~RealtimeFileSource() = default;

bool RealtimeFileSource::next(core::Frame& frame) {
  for (;;) {
    if (stop_.stop_requested()) return false;
    if (!inner_->next(frame)) return false;
    if (!clock_->sleepUntil(frame.utc_s, stop_)) return false;
    // Checked once the clock runs: a GPS-led start or step decides what was passed over.
    if (frame.utc_s >= std::max(play_from_utc_s_, clock_->passedOverUntilUtc())) return true;
    ++passed_over_;
  }
}

}  // namespace monoalt::capture
