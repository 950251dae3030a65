// Plays a recorded video at its recorded frame rate, so the whole daemon runs on any machine
// without capture cards. Frames keep their recorded UTC: the daemon's clock is the playback
// clock, so GPS fixes from the same session (gpsfake) and the frames stay on one time base and
// the pipeline sees exactly what replay sees.
#pragma once

#include <atomic>
#include <chrono>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>

#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

/// The session's time: recorded UTC advancing with the steady clock. Shared by the streams of one
/// bundle so that they stay in step as they were recorded.
///
/// A clock led by the GPS (`--from-bundle` with gpsfake) holds at its start time until the first
/// fix arrives, then runs from that fix's time (or from its start time once the GPS reaches it),
/// whichever order the GPS and the daemon started in, and follows the fixes: one ahead steps it
/// forward; one behind slows it (at most to kMinRate, for kSlew_s after that fix) until the GPS
/// catches up, since gpsfake plays slower than real time (0.9x here, less when starved) and the frames must
/// not run away from the fixes. It never goes back, and without fixes it runs on at the steady
/// rate, so a GPS that stops leaves the frames playing and the failsafe acting on their time.
class PlaybackClock {
public:
  enum class Start {
    now,          ///< runs from construction at the steady rate
    at_first_fix  ///< holds until follow() first sees a fix within the recording
  };
  /// What follow() did with a fix.
  enum class Followed {
    started,  ///< the first fix: the clock runs from its time (or holds until the GPS reaches the start)
    stepped,  ///< the fix was ahead: the clock moved forward to it
    slowed,   ///< the fix was behind (or the clock still holds at its start): the clock waits for the GPS
    outside,  ///< the fix is not within the recording's time (see the constructor): ignored
    fixed     ///< a clock of Start::now follows nothing
  };
  /// Recorded time this far before the first frame still belongs to the recording (a GPS log that
  /// begins some seconds before the cameras); a fix earlier than that is another flight's.
  static constexpr double kMaxLead_s = 60.0;
  /// A step forward longer than this passes over the frames it jumps (the frames of a GPS gap).
  static constexpr double kPassOver_s = 0.2;
  /// Behind the GPS by e seconds, the clock runs at 1 - e / kSlewTau_s, never below kMinRate,
  /// for kSlew_s after the fix. kMinRate is far below gpsfake's rate on a loaded machine (0.85 let
  /// a starved gpsfake fall 1.5 s behind the frames, then catch up for 30 s, every pair stale);
  /// while the GPS lags, failsafe timeouts on the session clock stretch by 1 / kMinRate at most,
  /// and a GPS that stops has the clock at the steady rate again kSlew_s after its last fix.
  static constexpr double kSlewTau_s = 0.25;
  static constexpr double kMinRate = 0.5;
  static constexpr double kSlew_s = 1.0;

  /// `start_utc_s` is the recorded time that plays at the moment of construction (Start::now) or
  /// that the clock holds until the first fix (Start::at_first_fix); `end_utc_s` the recording's
  /// last time (fixes after it are ignored; infinity: no end).
  explicit PlaybackClock(double start_utc_s, Start start = Start::now,
                         double end_utc_s = std::numeric_limits<double>::infinity());
  [[nodiscard]] double nowUtc() const;
  /// Running: a fix has come and the clock has left its start time (or it is a Start::now clock).
  [[nodiscard]] bool started() const;
  /// When the clock started running (steady time), nullopt before.
  [[nodiscard]] std::optional<std::chrono::steady_clock::time_point> startedAt() const;
  /// Frames recorded before this time were passed over by a start or a step (never played).
  [[nodiscard]] double passedOverUntilUtc() const;
  /// A GPS fix's time, as it arrives (Start::at_first_fix only).
  Followed follow(double fix_utc_s);
  /// Sleeps until the clock has started and reached `utc_s`; false if stopped first.
  bool sleepUntil(double utc_s, const std::stop_token& stop) const;

private:
  [[nodiscard]] double nowLocked(std::chrono::steady_clock::time_point t) const;
  [[nodiscard]] bool runningLocked(std::chrono::steady_clock::time_point t) const;

  mutable std::mutex mutex_;
  double floor_utc_s_, end_utc_s_;
  bool follows_;                                  ///< Start::at_first_fix
  bool fixed_ = false;                            ///< a fix has come (or Start::now)
  std::chrono::steady_clock::time_point run_at_;  ///< when it leaves floor_utc_s_
  std::chrono::steady_clock::time_point anchor_;  ///< when anchor_utc_s_ played
  double anchor_utc_s_;
  double rate_ = 1.0;   ///< for slew_s_ after anchor_, then 1
  double slew_s_ = 0.0;
  double passed_over_utc_s_;
};

class RealtimeFileSource final : public FrameSource {
public:
  /// Opens the video and frames CSV (CaptureError as VideoFileSource) and decodes ahead on its
  /// own thread. Each frame is delivered when `clock` reaches its recorded UTC; frames the clock
  /// passed over (before a GPS-led start, in a step forward) and those before `play_from_utc_s`
  /// are skipped.
  RealtimeFileSource(const std::string& video_path, const std::string& frames_csv_path,
                     std::shared_ptr<const PlaybackClock> clock, std::stop_token stop,
                     double play_from_utc_s = -std::numeric_limits<double>::infinity());
  ~RealtimeFileSource() override;
  /// False at the end of the file or once stopped.
  bool next(core::Frame& frame) override;
  [[nodiscard]] std::string describe() const override { return description_; }
  /// Frames skipped because the clock had passed them.
  [[nodiscard]] std::size_t passedOver() const { return passed_over_; }

private:
  std::unique_ptr<FrameSource> inner_;
  std::string description_;
  std::shared_ptr<const PlaybackClock> clock_;
  std::stop_token stop_;
  double play_from_utc_s_;
  std::size_t passed_over_ = 0;
};

}  // namespace monoalt::capture
