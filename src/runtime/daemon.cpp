// The live daemon's wiring around one FlightSession (replay's): start and stop, its results, the control loop.
#include "monoalt/runtime/daemon.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <thread>

#include "daemon_impl.hpp"
#include "monoalt/capture/realtime_source.hpp"
#include "monoalt/mavlink/boot_clock.hpp"
#include "monoalt/runtime/parts_pool.hpp"
#include "monoalt/runtime/time_overlap.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::runtime {
namespace {

// The control loop writes at least this often (failsafes act between frames too).
constexpr auto kControlTick = std::chrono::milliseconds(20);
// At stop, a write still hanging after this long: the process exits without the neutral write.
constexpr double kStopWriteWait_s = 2.0;
// Pairs compensated with the autopilot's attitude in a row that clear its alarm (one second).
constexpr int kAutopilotClearPairs = 30;

}  // namespace

void Daemon::Impl::fail(const std::string& what) {
  std::lock_guard lock(mutex);
  if (fatal.empty()) fatal = what;
  spdlog::critical("{}", what);
}

void Daemon::Impl::altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& s,
                                    const vision::MotionField& motion) {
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

void Daemon::Impl::skylineMeasured(const core::Frame& frame, const session::SkylineSample& s) {
  resultReady(forward, forward_arrival);
  if (recorder) recorder->pushSkyline(s);
  if (options.keep_view_frames) {
    view.forward = frame;
    view.skyline = s;
    view.has_skyline = true;
    view.forward_principal_point_px = settings().forward.principal_point_px;
  }
}

void Daemon::Impl::resultReady(StreamState& st, Clock::time_point arrival) {
  pending_latency.emplace_back(&st, arrival);
  new_result = true;
  wake.notify_all();
}

/// Each ATTITUDE the link received, its time_boot_ms on the session's time line (the receive
/// time is taken on the steady clock by the link's thread and carried to now()'s line here).
void Daemon::Impl::attitudeLoop(const std::stop_token& stop) {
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

control::ModeChange Daemon::Impl::requestMode(control::Mode m, const std::string& from) {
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

void Daemon::Impl::controlLoop(const std::stop_token& stop) {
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
void Daemon::Impl::checkRecording(double utc_s) {
  if (!recorder || recording_alarm) return;
  const std::string err = recorder->error();
  if (err.empty()) return;
  recording_alarm = true;
  alarms.raise("recording", err + "; recording stopped (what was written replays), control goes on", utc_s);
}

std::string Daemon::Impl::handleCtl(ControlCommand request) {
  if (request == ControlCommand::status) return formatStatus(status());
  const bool automatic = request == ControlCommand::automatic;
  const control::ModeChange c =
      requestMode(automatic ? control::Mode::automatic : control::Mode::manual, "monoalt ctl");
  return c.accepted ? std::string("OK ") + (automatic ? "AUTO" : "MANUAL") + "\n" : "REFUSED: " + c.reason + "\n";
}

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
    spdlog::warn(
        "gps.source: nmea_log on the system clock (no file capture source): the log's fixes are in the "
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
    m.recorder =
        std::make_unique<Recorder>(m.options.record_dir, m.options.flight_yaml_text, m.settings().live.record_codec);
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
    m.threads.emplace_back(guarded("down capture", [this](std::stop_token st) { impl_->captureLoop(impl_->down, st); }),
                           stop);
  } else {
    m.alarms.raise("down camera", "capture.down.source: none: no altitude, AUTO impossible", m.now());
  }
  if (m.mavlink && m.autopilotCompensation()) {
    m.threads.emplace_back(guarded("attitude", [this](std::stop_token st) { impl_->attitudeLoop(st); }), stop);
  }
  if (m.forward.enabled) {
    m.threads.emplace_back(guarded("forward pipeline", [this](std::stop_token st) { impl_->forwardLoop(st); }), stop);
    m.threads.emplace_back(
        guarded("forward capture", [this](std::stop_token st) { impl_->captureLoop(impl_->forward, st); }), stop);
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
      spdlog::critical(
          "stopping: a D/A write has not returned for {:.3f} s (the driver hangs): exiting without the "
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
  m.gps_source.reset();                // a gpsd client leaves gpsd (WATCH_DISABLE) when the daemon stops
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
