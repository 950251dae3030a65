// The live daemon's threads and wiring: the devices' loops around one FlightSession, the same
// one replay drives; this file only moves data between it and the devices.
#include "monoalt/runtime/daemon.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>

#include <spdlog/spdlog.h>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/capture/open_frame_source.hpp"
#include "monoalt/capture/realtime_source.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/core/statistics.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/dac/open_analog_sink.hpp"
#include "monoalt/gpsd/gps_source.hpp"
#include "monoalt/mavlink/boot_clock.hpp"
#include "monoalt/runtime/control_socket.hpp"
#include "monoalt/runtime/daemon_queues.hpp"
#include "monoalt/runtime/live_fix_screen.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/runtime/parts_pool.hpp"
#include "monoalt/session/flight_session.hpp"
#include "monoalt/runtime/recorder.hpp"
#include "monoalt/runtime/time_overlap.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::runtime {
namespace {

using Clock = std::chrono::steady_clock;

// Frames waiting between capture and pipeline: 4 frames (133 ms) ride out a scheduling hiccup
// on a busy laptop; a pipeline further behind than that should skip to newer frames.
constexpr std::size_t kFrameQueueDepth = 4;
// A device that failed is tried again this often.
constexpr double kReopen_s = 1.0;
// The control loop writes at least this often (failsafes act between frames too).
constexpr auto kControlTick = std::chrono::milliseconds(20);
// A D/A write that has not returned for this long hangs in its driver: the outputs are frozen.
constexpr double kDacWriteHang_s = 0.25;
// At stop, a write still hanging after this long: the process exits without the neutral write.
constexpr double kStopWriteWait_s = 2.0;
constexpr std::size_t kLatencySamples = 20000;
// Pairs compensated with the autopilot's attitude in a row that clear its alarm (one second).
constexpr int kAutopilotClearPairs = 30;

double seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }

double systemUtc() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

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
  bool open = false;                 ///< a source is open and being read
  Clock::time_point last_frame;      ///< the last frame's arrival, or the source's opening
  bool stalled = false;              ///< its stall alarm is raised
  int next_index = 0;                ///< the capture thread's: frames numbered as the recording numbers them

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
  StreamStatus status() {
    StreamStatus s;
    s.name = name;
    s.drops = queue.dropped();
    std::lock_guard lock(mutex);
    s.source = source;
    const auto now = Clock::now();
    while (!recent.empty() && now - recent.front() > std::chrono::seconds(1)) recent.pop_front();
    s.up = up && !recent.empty();
    s.fps = static_cast<double>(recent.size());
    s.frames = frames;
    s.latency_count = latency_ms.size();
    if (!latency_ms.empty()) {
      std::vector<double> v(latency_ms.begin(), latency_ms.end());
      std::sort(v.begin(), v.end());
      s.latency_median_ms = core::sortedQuantile(v, 0.5);
      s.latency_p99_ms = core::sortedQuantile(v, 0.99);
    }
    return s;
  }
};

std::string fmt3(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

}  // namespace

std::string formatStatus(const DaemonStatus& s) {
  std::ostringstream o;
  auto stream = [&](const StreamStatus& st) {
    o << st.name << ": " << (st.up ? "up" : "DOWN") << ", " << fmt3(st.fps) << " fps, " << st.frames << " frames, "
      << st.drops << " drops, latency median " << fmt3(st.latency_median_ms) << " ms p99 " << fmt3(st.latency_p99_ms)
      << " ms (n=" << st.latency_count << "), source " << st.source;
    if (st.record_drops > 0) o << ", " << st.record_drops << " frames not recorded";
    o << "\n";
  };
  o << "mode: " << control::modeName(s.mode) << "\n";
  o << "utc: " << fmt3(s.utc_s) << "\n";
  o << "target_altitude_m: " << fmt3(s.target_altitude_m) << "\n";
  o << "altitude_m: " << fmt3(s.altitude_m) << " (age " << fmt3(s.altitude_age_s) << " s"
    << (s.altitude_reason.empty() ? "" : ", last pair: " + s.altitude_reason) << ")\n";
  o << "roll_deg: " << fmt3(s.roll_deg) << "\n";
  o << "pitch_v: " << fmt3(s.pitch_v) << (s.pitch_failsafe ? " (failsafe)" : "") << "\n";
  o << "roll_v: " << fmt3(s.roll_v) << (s.roll_failsafe ? " (failsafe)" : "") << "\n";
  o << "dac: " << (s.dac_ok ? "ok " : "FAILED ") << s.dac;
  if (s.dac_write_failures > 0)
    o << " (" << s.dac_write_failures << " failed writes, the last: " << s.dac_last_failure << ")";
  o << "\n";
  o << "gps: " << s.gps_state << ", speed " << fmt3(s.gps_speed_mps) << " m/s, " << s.gps_fixes << " fixes\n";
  stream(s.down);
  stream(s.forward);
  o << "recording: " << (s.recording.empty() ? "off" : s.recording) << "\n";
  o << "mavlink: " << (s.mavlink.empty() ? "off" : s.mavlink) << "\n";
  o << "alarms: " << s.alarms.size() << "\n";
  for (const auto& a : s.alarms) o << "  " << a << "\n";
  return o.str();
}

/// The daemon's state: the session under one lock (`mutex`), the devices' threads around it.
/// Lock order: mutex, then a StreamState's or the Alarms' own (never the other way).
struct Daemon::Impl final : session::SessionListener {
  DaemonOptions options;
  const Settings& settings() const { return options.settings; }
  std::shared_ptr<capture::PlaybackClock> playback;  // file sources: the session runs on recorded time
  bool gps_leads_playback = false;                   // ... led by a live GPS (see PlaybackClock)
  TimeSpan played_frames;                            // ... the span of its frames
  dac::DacConfig dac_config;
  Alarms alarms;
  StreamState down, forward;
  std::unique_ptr<Recorder> recorder;
  std::unique_ptr<gpsd::GpsSource> gps_source;  ///< opened by start(), then the gps thread's alone
  std::unique_ptr<ControlSocketServer> ctl;
  std::unique_ptr<MavlinkLink> mavlink;  ///< mavlink.endpoint set: DISTANCE_SENSOR per valid pair
  std::stop_source stopper;
  std::vector<std::jthread> threads;
  std::atomic<bool> started{false}, stopped{false};
  /// When the D/A write in progress began (steady clock, ns since its epoch); 0: none.
  std::atomic<std::int64_t> dac_write_since_ns{0};
  std::atomic<bool> control_exited{false};

  // Everything below is guarded by `mutex`, but `sink`, which only the control thread uses
  // (start() and stop() run when it does not).
  mutable std::mutex mutex;
  std::condition_variable_any wake;  ///< a result to write, or a mode change
  std::unique_ptr<session::FlightSession> session;
  bool new_result = false;
  std::deque<Clock::time_point> down_arrivals;  ///< of downward frames given to the session, not yet measured
  Clock::time_point forward_arrival;            ///< of the forward frame being measured
  std::vector<std::pair<StreamState*, Clock::time_point>> pending_latency;
  std::string fatal;
  bool dac_ok = false;
  std::string dac_text;
  std::size_t dac_write_failures = 0;
  std::string dac_last_failure;
  ViewState view;
  std::unique_ptr<dac::AnalogSink> sink;
  mavlink::BootClock boot_clock;        ///< the autopilot's time_boot_ms on now()'s line
  std::uint64_t autopilot_samples = 0;  ///< ATTITUDE given to the session
  int autopilot_streak = 0;             ///< compensated pairs in a row

  double now() const { return playback ? playback->nowUtc() : systemUtc(); }

  /// An NMEA log plays on the session clock, so its fixes and the frames share one time line.
  gpsd::LogClock sessionClock() const {
    return {[this] { return now(); },
            [](double s) { std::this_thread::sleep_for(std::chrono::duration<double>(std::max(0.0, s))); }};
  }

  void fail(const std::string& what) {
    std::lock_guard lock(mutex);
    if (fatal.empty()) fatal = what;
    spdlog::critical("{}", what);
  }

  // ---- session results (called by the session, with `mutex` held) -------------------------
  void altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& s,
                        const vision::MotionField& motion) override {
    Clock::time_point arrival = Clock::now();
    if (!down_arrivals.empty()) {
      arrival = down_arrivals.front();
      down_arrivals.pop_front();
    }
    resultReady(down, arrival);
    if (recorder) recorder->pushAltitude(frame.index, s);
    if (mavlink) mavlink->publish(s, now() - s.utc_s);  // queued for the link's thread
    if (autopilotCompensation()) {
      // Cleared after a second of compensated pairs, not by each: a stream on the edge of the
      // rate (10 Hz) would raise and clear it pair by pair.
      if (session->downward().usedAutopilot()) {
        if (++autopilot_streak >= kAutopilotClearPairs) alarms.clear("autopilot attitude", s.utc_s);
      } else if (s.valid) {
        autopilot_streak = 0;
        alarms.raise("autopilot attitude",
                     std::string(autopilot_samples == 0 ? "no ATTITUDE received from the autopilot yet"
                                                        : "the autopilot's ATTITUDE does not cover the pair (late, "
                                                          "stale or sparser than 10 Hz)") +
                         ": pairs measured as with down.attitude_compensation: off",
                     s.utc_s);
      }
    }
    if (options.keep_view_frames) {
      view.down = frame;
      view.motion = motion;
      view.has_motion = frame.index > 0;
      view.down_row_scale = vision::rowScale(settings().motion.field);
    }
  }

  void skylineMeasured(const core::Frame& frame, const session::SkylineSample& s) override {
    resultReady(forward, forward_arrival);
    if (recorder) recorder->pushSkyline(s);
    if (options.keep_view_frames) {
      view.forward = frame;
      view.skyline = s;
      view.has_skyline = true;
      view.forward_principal_point_px = settings().forward.principal_point_px;
    }
  }

  void resultReady(StreamState& st, Clock::time_point arrival) {
    pending_latency.emplace_back(&st, arrival);
    new_result = true;
    wake.notify_all();
  }

  // ---- D/A (control thread) ----------------------------------------------------------------
  void openDac() {
    try {
      std::unique_ptr<dac::AnalogSink> s = dac::openAnalogSink(dac_config);
      s->write(now(), control::Mode::manual, control::kNeutral_v, control::kNeutral_v);
      setDac(true, s->describe());
      sink = std::move(s);
      // A crash (SIGSEGV, SIGABRT, ...) from now on leaves the outputs neutral, as SIGTERM does.
      dac::armFatalSignalNeutral(*sink);
      alarms.clear("dac", now());
    } catch (const dac::DacError& e) {
      setDac(false, e.what());
      alarms.raise("dac", e.what(), now());
    }
  }

  void setDac(bool ok, const std::string& text) {
    std::lock_guard lock(mutex);
    dac_ok = ok;
    dac_text = text;
  }

  // ---- capture -----------------------------------------------------------------------------
  /// `reopen`: after a fault, a file source starts at the present (a camera coming back).
  std::unique_ptr<capture::FrameSource> openSource(StreamState& st, const std::stop_token& stop, bool reopen) {
    capture::CaptureConfig config = st.config;
    if (reopen) config.play_from_utc_s = now();
    auto src = capture::openFrameSource(config, playback, stop);
    if (st.config.kind == capture::SourceKind::v4l2) spdlog::info("{}: {}", st.name, src->describe());
    return src;
  }

  /// Reads one opened source until it ends (true) or stops; a fault propagates.
  bool readSource(StreamState& st, capture::FrameSource& source, double& last_utc, std::size_t& stale,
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
        spdlog::warn("{}: pipeline behind, oldest queued frame dropped (at frame {}, utc {:.6f})", st.name,
                     frame.index, frame.utc_s);
      }
    }
  }

  void captureLoop(StreamState& st, const std::stop_token& stop) {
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
      const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(kReopen_s));
      while (!stop.stop_requested() && Clock::now() < until) std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  /// An open source that has said nothing for capture.stall_alarm_s (a stalled card or file,
  /// a decoder that hangs): its camera alarm, shown DOWN, as a lost camera. The session then has
  /// no frames, so the failsafe follows as for a lost camera; the next frame clears the alarm.
  void checkStall(StreamState& st, double utc_s) {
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
    alarms.raise(st.name + " camera",
                 source + ": no frame for more than " + fmt3(limit_s) + " s (capture.stall_alarm_s)", utc_s);
  }

  // ---- the autopilot's attitude into the session ---------------------------------------------
  [[nodiscard]] bool autopilotCompensation() const {
    return settings().attitude.mode == session::AttitudeSettings::Mode::mavlink;
  }

  /// Each ATTITUDE the link received, its time_boot_ms on the session's time line (the receive
  /// time is taken on the steady clock by the link's thread and carried to now()'s line here).
  void attitudeLoop(const std::stop_token& stop) {
    while (const std::optional<AttitudeReport> r = mavlink->nextAttitude(stop)) {
      const double receive_utc_s = now() - seconds(Clock::now() - r->received);
      std::lock_guard lock(mutex);
      const std::optional<double> utc_s = boot_clock.map(r->attitude.time_boot_ms, receive_utc_s);
      if (!utc_s) continue;  // reordered or repeated
      ++autopilot_samples;
      if (recorder) recorder->pushAutopilotAttitude(r->attitude, *utc_s, receive_utc_s);
      session->onAutopilotAttitude(autopilotAttitude(r->attitude, *utc_s));
    }
  }

  // ---- pipelines: frames into the session ---------------------------------------------------
  void downLoop(const std::stop_token& stop) {
    while (auto item = down.queue.pop(stop)) {
      std::lock_guard lock(mutex);
      down_arrivals.push_back(item->arrival);
      session->onDownFrame(item->frame);
    }
  }

  void forwardLoop(const std::stop_token& stop) {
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

  // ---- GPS -----------------------------------------------------------------------------------
  /// --from-bundle with a live gpsd (gpsfake): the frames play against the fixes' times.
  /// A live GPS whose time is not the recording's (a log a day off) before the playback started:
  /// the frames cannot follow it. One line with both spans, and the cameras' alarms say why
  /// nothing plays.
  void warnGpsOutsideFrames(double fix_utc_s) {
    std::string why = timeOverlapProblem({fix_utc_s, fix_utc_s}, played_frames);
    if (why.empty()) {  // within the frames' span but before the recording's lead-in ends
      why = "the GPS's time (" + core::isoUtc(fix_utc_s) + ") is not within the bundle's frames";
    }
    spdlog::warn("playback: {} ({}): the playback does not follow it", why, gps_source->describe());
    for (StreamState* st : {&down, &forward}) {
      if (!st->enabled || st->config.kind != capture::SourceKind::file) continue;
      alarms.raise(st->name + " camera", "playback waits for a GPS fix within the frames' time: " + why, now());
    }
  }

  void followGps(const std::vector<core::GpsFix>& fixes, bool& warned_outside) {
    for (const core::GpsFix& f : fixes) {
      const double before = playback->nowUtc();
      switch (playback->follow(f.utc_s)) {
        case capture::PlaybackClock::Followed::started:
          spdlog::info(
              "playback: started by the GPS's first fix (utc {:.3f}); the frames play from utc {:.3f} against "
              "the fix times",
              f.utc_s, playback->nowUtc());
          break;
        case capture::PlaybackClock::Followed::stepped:
          if (f.utc_s - before > capture::PlaybackClock::kPassOver_s) {
            spdlog::warn(
                "playback: the GPS is {:.3f} s ahead of the frames: stepped to utc {:.3f}, frames between "
                "passed over",
                f.utc_s - before, f.utc_s);
          }
          break;
        case capture::PlaybackClock::Followed::outside:
          // Before the start, nothing can play; after it (the GPS goes on past the last frame, or
          // jumps off the recording) the clock just stops following.
          if (!warned_outside && !playback->started()) {
            warnGpsOutsideFrames(f.utc_s);
          } else if (!warned_outside) {
            spdlog::warn("playback: the GPS's time ({}) is not within the bundle's frames: the playback does not "
                         "follow it",
                         core::isoUtc(f.utc_s));
          }
          warned_outside = true;
          break;
        default:
          break;
      }
    }
  }

  void gpsLoop(const std::stop_token& stop) {
    auto last_fix = Clock::now();
    LiveFixScreen screen(settings().gps_plausibility, [](const std::string& w) { spdlog::warn("{}", w); });
    bool warned_outside = false;
    while (!stop.stop_requested()) {
      const gpsd::GpsPoll p = gps_source->poll(0.05);
      if (playback && gps_leads_playback) followGps(p.fixes, warned_outside);
      if (recorder) {
        for (const auto& s : p.nmea) recorder->pushNmea(s);
      }
      const double t = now();
      if (!p.fixes.empty()) last_fix = Clock::now();
      // Silence (a quiet receiver, the end of a log) or a lost gpsd: the fixes stop, so the speed
      // goes stale (SPEC section 3).
      const bool silent = p.connected && seconds(Clock::now() - last_fix) > settings().speed.max_age_s;
      session::GpsLink link;
      {
        std::lock_guard lock(mutex);
        for (const auto& f : screen.plausible(p.fixes, t)) session->onGpsFix(f);
        link = session->state().gps;
        if (!p.connected || silent) {
          link = {false, p.connected ? "silent" : "lost", false};
        } else if (!p.fixes.empty()) {
          const bool position = p.fixes.back().has_position;
          link = {position, position ? "fix" : "no fix", true};
        }
        if (session->onGpsLink(link)) {
          spdlog::warn("mode MANUAL (GPS {}): AUTO needs the operator again once the GPS is back", link.state);
          new_result = true;
          wake.notify_all();
        }
      }
      if (!p.warning.empty()) spdlog::warn("{}", p.warning);
      if (!p.error.empty()) alarms.raise("gps", p.error + "; reconnecting", t);
      if (silent) {
        alarms.raise("gps", "no report from " + gps_source->describe() + " for more than " +
                                fmt3(settings().speed.max_age_s) + " s (gps.max_age_s): no altitude",
                     t);
      } else if (p.connected && !p.fixes.empty()) {
        alarms.clear("gps", t);
        if (link.has_fix) {
          alarms.clear("gps fix", t);
        } else {
          alarms.raise("gps fix", "receiver reports no position fix", t);
        }
      }
    }
  }

  // ---- control -------------------------------------------------------------------------------
  control::ModeChange requestMode(control::Mode m, const std::string& from) {
    std::lock_guard lock(mutex);
    const control::ModeChange c = session->requestMode(m, now(), dac_ok, dac_text);
    if (c.accepted) {
      spdlog::info("mode {} ({})", control::modeName(session->mode()), from);
    } else {
      spdlog::warn("AUTO refused ({}): {}", from, c.reason);
    }
    new_result = true;
    wake.notify_all();
    return c;
  }

  static std::int64_t steadyNs(Clock::time_point t) {
    return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
  }

  /// How long the D/A write in progress has been running (0: none).
  double dacWriteRunning_s() const {
    const std::int64_t since = dac_write_since_ns.load();
    return since == 0 ? 0.0 : 1e-9 * static_cast<double>(steadyNs(Clock::now()) - since);
  }

  /// Writes one output; a failed write is MANUAL and a reopen. Watched by dacWatchLoop.
  void writeDac(const control::ControlOutput& out) {
    struct Watched {
      std::atomic<std::int64_t>& since;
      explicit Watched(std::atomic<std::int64_t>& s) : since(s) { since = std::max<std::int64_t>(1, steadyNs(Clock::now())); }
      ~Watched() { since = 0; }
      Watched(const Watched&) = delete;
      Watched& operator=(const Watched&) = delete;
    };
    try {
      const Watched watched(dac_write_since_ns);
      sink->write(out.utc_s, out.mode, out.pitch_v, out.roll_v);
    } catch (const dac::DacError& e) {
      alarms.raise("dac", std::string(e.what()) + "; MANUAL, reopening", out.utc_s);
      setDac(false, e.what());
      {
        std::lock_guard lock(mutex);
        ++dac_write_failures;
        dac_last_failure = e.what();
      }
      requestMode(control::Mode::manual, "D/A failure");
      sink.reset();
    }
  }

  /// A D/A write that does not return (a driver or a USB device that hangs) freezes the outputs
  /// at their last voltages and nothing here can unfreeze them: the alarm tells the operator to
  /// take over on the transmitter, and the mode goes MANUAL, so that the write after it (if the
  /// driver ever returns) is neutral.
  void dacWatchLoop(const std::stop_token& stop) {
    bool hung = false;
    std::string dac_where;  // the D/A that hangs
    while (!stop.stop_requested()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      const double running_s = dacWriteRunning_s();
      if (!hung && running_s > kDacWriteHang_s) {
        hung = true;
        std::string where;
        {
          std::lock_guard lock(mutex);
          where = dac_text;
        }
        alarms.raise("dac", where + ": a write has not returned for " + fmt3(running_s) +
                                " s (the driver hangs): the outputs are frozen at their last voltages; take over on "
                                "the transmitter",
                     now());
        setDac(false, where + ": a write hangs");  // AUTO refused until it returns
        requestMode(control::Mode::manual, "D/A write hangs");
        dac_where = where;
      } else if (hung && running_s == 0.0) {
        hung = false;
        setDac(true, dac_where);
        alarms.clear("dac", now());
      }
    }
  }

  /// The mode switch line: a rising edge asks for AUTO, a falling edge for MANUAL.
  struct ModeLine {
    std::unique_ptr<dac::ComediDigitalInput> line;
    bool level = false;
    Clock::time_point next_retry = Clock::now();
  };
  void pollModeLine(ModeLine& m, double utc_s) {
    try {
      if (!m.line && Clock::now() >= m.next_retry) {
        m.next_retry = Clock::now() + std::chrono::seconds(1);
        m.line = dac::openModeInput(dac_config);
        m.level = m.line->read();
        alarms.clear("mode switch", utc_s);
      }
      if (m.line) {
        const bool level = m.line->read();
        if (level != m.level) requestMode(level ? control::Mode::automatic : control::Mode::manual, m.line->describe());
        m.level = level;
      }
    } catch (const dac::DacError& e) {
      alarms.raise("mode switch", e.what(), utc_s);
      m.line.reset();
    }
  }

  void controlLoop(const std::stop_token& stop) {
    ModeLine mode_line;
    auto next_dac_retry = Clock::now();
    while (!stop.stop_requested()) {
      std::vector<std::pair<StreamState*, Clock::time_point>> consumed;
      control::ControlOutput out;
      {
        std::unique_lock lock(mutex);
        wake.wait_for(lock, stop, kControlTick, [&] { return new_result; });
        if (stop.stop_requested()) break;
        const double t = now();
        session->expire(t);  // a downward frame whose forward frames are late is measured now
        new_result = false;
        consumed.swap(pending_latency);
        out = session->tick(t);
      }
      if (sink) {
        writeDac(out);
      } else if (Clock::now() >= next_dac_retry) {
        next_dac_retry = Clock::now() + std::chrono::seconds(1);
        openDac();
      }
      const auto written = Clock::now();
      for (auto& [st, arrival] : consumed) st->latency(1e3 * seconds(written - arrival));
      if (dac_config.hasModeInput()) pollModeLine(mode_line, out.utc_s);
      checkStall(down, out.utc_s);
      checkStall(forward, out.utc_s);
      checkRecording(out.utc_s);
    }
  }

  /// A recording that could not write (a full disk) has stopped, whole up to there: its alarm,
  /// once; the control goes on.
  bool recording_alarm = false;  ///< the control thread's
  void checkRecording(double utc_s) {
    if (!recorder || recording_alarm) return;
    const std::string err = recorder->error();
    if (err.empty()) return;
    recording_alarm = true;
    alarms.raise("recording", err + "; recording stopped (what was written replays), control goes on", utc_s);
  }

  std::string handleCtl(ControlCommand request) {
    if (request == ControlCommand::status) return formatStatus(status());
    const bool automatic = request == ControlCommand::automatic;
    const control::ModeChange c =
        requestMode(automatic ? control::Mode::automatic : control::Mode::manual, "monoalt ctl");
    return c.accepted ? std::string("OK ") + (automatic ? "AUTO" : "MANUAL") + "\n" : "REFUSED: " + c.reason + "\n";
  }

  DaemonStatus status() {
    DaemonStatus s;
    s.utc_s = now();
    {
      std::lock_guard lock(mutex);
      if (session) {
        const session::SessionState st = session->state();
        s.mode = st.mode;
        s.altitude_m = st.input.altitude_m;
        s.altitude_age_s = s.utc_s - st.input.altitude_utc_s;
        s.altitude_reason = st.altitude_reason;
        s.roll_deg = st.input.roll_deg;
        s.pitch_v = st.output.pitch_v;
        s.roll_v = st.output.roll_v;
        s.pitch_failsafe = st.output.pitch_failsafe;
        s.roll_failsafe = st.output.roll_failsafe;
        s.gps_state = st.gps.state;
        s.gps_speed_mps = st.gps.has_fix ? st.gps_speed_mps : core::kNaN;
        s.gps_fixes = st.gps_fixes;
      }
      s.dac_ok = dac_ok;
      s.dac = dac_text;
      s.dac_write_failures = dac_write_failures;
      s.dac_last_failure = dac_last_failure;
    }
    s.target_altitude_m = settings().control.pitch.target_altitude_m;
    s.down = down.status();
    s.forward = forward.status();
    if (recorder) {
      s.recording = recorder->dir() + (recorder->error().empty() ? "" : " (stopped: write error)");
      s.down.record_drops = recorder->dropped("down");
      s.forward.record_drops = recorder->dropped("forward");
    }
    if (mavlink) {
      const MavlinkCounters c = mavlink->counters();
      s.mavlink = mavlink->describe() + ", " + std::to_string(c.heartbeats) + " heartbeats, " +
                  std::to_string(c.distances) + " distances, " + std::to_string(c.send_errors) + " send errors";
      if (const std::optional<AttitudeReport> a = mavlink->latestAttitude()) {
        s.mavlink += "; ATTITUDE from " + std::to_string(a->system_id) + "/" + std::to_string(a->component_id) +
                     ": roll " + fmt3(core::kRadToDeg * a->attitude.roll_rad) + " pitch " + fmt3(core::kRadToDeg * a->attitude.pitch_rad) +
                     " deg, " + fmt3(seconds(Clock::now() - a->received)) + " s ago (" +
                     std::to_string(c.attitudes) + " received)";
      }
      if (autopilotCompensation()) {
        std::lock_guard lock(mutex);
        const std::optional<double> offset = boot_clock.offset_s();
        s.mavlink += "; attitude compensation: " + std::to_string(autopilot_samples) + " ATTITUDE used" +
                     (offset ? ", time_boot 0 at utc " + fmt3(*offset) : std::string()) + ", " +
                     std::to_string(boot_clock.reboots()) + " autopilot reboots";
      }
    }
    s.alarms = alarms.list();
    return s;
  }
};

Daemon::Daemon(DaemonOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  impl_->down.name = "down";
  impl_->forward.name = "forward";
  const Settings& s = impl_->settings();
  impl_->down.config = captureConfig(s.live.down, s.down);
  impl_->forward.config = captureConfig(s.live.forward, s.forward);
  impl_->dac_config = dacConfig(s);
  impl_->down.enabled = impl_->down.config.kind != capture::SourceKind::none;
  impl_->forward.enabled = impl_->forward.config.kind != capture::SourceKind::none;
}

Daemon::~Daemon() { stop(); }

double Daemon::nowUtc() const { return impl_->now(); }

void Daemon::start() {
  Impl& m = *impl_;
  if (m.started.exchange(true)) return;
  // File sources play on the recorded time line, from the first downward frame on.
  // With a live gpsd (gpsfake of the bundle's log), the clock follows the GPS: frames wait for the
  // first fix, whichever started first. An NMEA log plays on this clock: it cannot lead it.
  m.gps_leads_playback = m.settings().gps_source == gpsd::GpsSourceKind::gpsd;
  for (StreamState* st : {&m.down, &m.forward}) {
    if (!st->enabled || st->config.kind != capture::SourceKind::file || m.playback) continue;
    try {
      const std::vector<double> frames_utc_s = capture::readFramesCsv(st->config.frames_csv);
      m.playback = std::make_shared<capture::PlaybackClock>(
          frames_utc_s.front(),
          m.gps_leads_playback ? capture::PlaybackClock::Start::at_first_fix : capture::PlaybackClock::Start::now,
          frames_utc_s.back());
      m.played_frames = spanOf(frames_utc_s);
    } catch (const capture::CaptureError& e) {
      throw std::runtime_error(e.what());
    }
  }
  // The GPS: a log that cannot be read is a configuration error, as a frames CSV is above.
  try {
    m.gps_source = gpsd::openGpsSource(gpsConfig(m.settings()), m.sessionClock());
  } catch (const gpsd::GpsSourceError& e) {
    throw std::runtime_error(e.what());
  }
  // A recorded log beside recorded frames (--from-bundle): they must share a time line.
  const auto [first_fix_utc_s, last_fix_utc_s] = m.gps_source->recordedSpan();
  const std::string apart = timeOverlapProblem({first_fix_utc_s, last_fix_utc_s}, m.played_frames);
  if (!apart.empty()) spdlog::warn("{}: {}", m.settings().gps_nmea_log, apart);
  if (m.settings().gps_source == gpsd::GpsSourceKind::nmea_log && !m.playback) {
    spdlog::warn("gps.source: nmea_log on the system clock (no file capture source): the log's fixes are in the "
                 "past, they all come at once");
  }
  // The session: the downward frames' matcher on two threads when motion.threads says so.
  m.session = std::make_unique<session::FlightSession>(
      m.settings(), m.forward.enabled, gps::GroundSpeedEstimator({}, m.settings().speed),
      loadCalibrationTable(m.settings()), makePartsExecutor(m.settings().motion.threads));
  m.session->setListener(impl_.get());
  if (const std::optional<MavlinkConfig> link = mavlinkConfig(m.settings())) {
    m.mavlink = std::make_unique<MavlinkLink>(*link);
  }
  if (!m.options.record_dir.empty()) {
    m.recorder = std::make_unique<Recorder>(m.options.record_dir, m.options.flight_yaml_text, m.settings().live.record_codec);
  }
  m.ctl = std::make_unique<ControlSocketServer>(expandSocketPath(m.settings().live.socket),
                                                [this](ControlCommand r) { return impl_->handleCtl(r); });
  spdlog::info("control socket {}", expandSocketPath(m.settings().live.socket));
  m.openDac();
  if (m.playback && m.gps_leads_playback) {
    for (StreamState* st : {&m.down, &m.forward}) {
      if (!st->enabled || st->config.kind != capture::SourceKind::file) continue;
      m.alarms.raise(st->name + " camera",
                     "playback waits for the first fix from " + m.gps_source->describe() +
                         " (the frames play against the GPS's time)",
                     m.now());
    }
  }
  const std::stop_token stop = m.stopper.get_token();
  struct ExitFlag {  // set when the thread's body leaves, by return or by exception
    std::atomic<bool>& flag;
    explicit ExitFlag(std::atomic<bool>& f) : flag(f) {}
    ~ExitFlag() { flag = true; }
    ExitFlag(const ExitFlag&) = delete;
    ExitFlag& operator=(const ExitFlag&) = delete;
  };
  auto guarded = [this](const char* name, auto body) {
    return [this, name, body](std::stop_token st) {
      dac::useFatalSignalStack();  // a stack overflow here still drives the outputs neutral
      try {
        body(st);
      } catch (const std::exception& e) {
        impl_->fail(std::string(name) + " thread: " + e.what());
      }
    };
  };
  m.threads.emplace_back(guarded("control",
                                 [this](std::stop_token st) {
                                   const ExitFlag exited(impl_->control_exited);
                                   impl_->controlLoop(st);
                                 }),
                         stop);
  m.threads.emplace_back(guarded("dac watch", [this](std::stop_token st) { impl_->dacWatchLoop(st); }), stop);
  m.threads.emplace_back(guarded("gps", [this](std::stop_token st) { impl_->gpsLoop(st); }), stop);
  if (m.down.enabled) {
    m.threads.emplace_back(guarded("down pipeline", [this](std::stop_token st) { impl_->downLoop(st); }), stop);
    m.threads.emplace_back(guarded("down capture", [this](std::stop_token st) { impl_->captureLoop(impl_->down, st); }), stop);
  } else {
    m.alarms.raise("down camera", "capture.down.source: none: no altitude, AUTO impossible", m.now());
  }
  if (m.mavlink && m.autopilotCompensation()) {
    m.threads.emplace_back(guarded("attitude", [this](std::stop_token st) { impl_->attitudeLoop(st); }), stop);
  }
  if (m.forward.enabled) {
    m.threads.emplace_back(guarded("forward pipeline", [this](std::stop_token st) { impl_->forwardLoop(st); }), stop);
    m.threads.emplace_back(guarded("forward capture", [this](std::stop_token st) { impl_->captureLoop(impl_->forward, st); }), stop);
  }
}

void Daemon::stop() noexcept {
  Impl& m = *impl_;
  if (!m.started || m.stopped.exchange(true)) return;
  m.stopper.request_stop();
  m.wake.notify_all();
  // A control thread stuck in a D/A write that never returns cannot be joined: rather than hang,
  // close the recording and exit (the outputs stay where the driver froze them).
  while (!m.threads.empty() && !m.control_exited) {
    if (m.dacWriteRunning_s() > kStopWriteWait_s) {
      spdlog::critical("stopping: a D/A write has not returned for {:.3f} s (the driver hangs): exiting without the "
                       "neutral write, the outputs stay frozen",
                       m.dacWriteRunning_s());
      if (m.recorder) m.recorder->close();
      spdlog::default_logger()->flush();
      std::_Exit(1);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  for (auto& t : m.threads) {
    if (t.joinable()) t.join();
  }
  m.threads.clear();
  // The control socket's thread reads the status, which reads everything below: it goes first.
  m.ctl.reset();
  m.mavlink.reset();
  m.gps_source.reset();  // a gpsd client leaves gpsd (WATCH_DISABLE) when the daemon stops
  if (m.sink) m.sink->close(m.now());  // neutral 2.5 V on both outputs
  if (m.recorder) {
    m.recorder->close();
    const std::string err = m.recorder->error();
    if (!err.empty()) spdlog::error("recording: {}", err);
  }
  const DaemonStatus s = m.status();
  for (const StreamStatus* st : {&s.down, &s.forward}) {
    if (st->frames == 0) continue;
    spdlog::info("{}: {} frames, {} dropped, latency frame->D/A median {:.3f} ms p99 {:.3f} ms (n={})", st->name,
                 st->frames, st->drops, st->latency_median_ms, st->latency_p99_ms, st->latency_count);
  }
  spdlog::info("stopped: outputs neutral (2.5 V){}", m.recorder ? ", recording closed in " + m.recorder->dir() : "");
}

control::ModeChange Daemon::requestMode(control::Mode mode) { return impl_->requestMode(mode, "operator view"); }

DaemonStatus Daemon::status() const { return impl_->status(); }

ViewState Daemon::view() const {
  ViewState v;
  {
    std::lock_guard lock(impl_->mutex);
    v = impl_->view;
  }
  v.status = impl_->status();
  return v;
}

std::string Daemon::fatalError() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->fatal;
}

}  // namespace monoalt::runtime
