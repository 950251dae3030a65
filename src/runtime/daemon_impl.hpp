// The live daemon's state and its threads' functions, shared by daemon.cpp and its parts in daemon_*.cpp.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "daemon_status.hpp"
#include "monoalt/capture/open_frame_source.hpp"
#include "monoalt/capture/realtime_source.hpp"
#include "monoalt/dac/open_analog_sink.hpp"
#include "monoalt/gpsd/gps_source.hpp"
#include "monoalt/mavlink/boot_clock.hpp"
#include "monoalt/runtime/control_socket.hpp"
#include "monoalt/runtime/daemon.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/runtime/recorder.hpp"
#include "monoalt/runtime/time_overlap.hpp"
#include "monoalt/session/flight_session.hpp"

namespace monoalt::runtime {

inline double systemUtc() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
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

  bool recording_alarm = false;  ///< the control thread's

  double now() const { return playback ? playback->nowUtc() : systemUtc(); }
  gpsd::LogClock sessionClock() const;  // daemon_gps.cpp
  void fail(const std::string& what);

  // ---- session results (daemon.cpp; called by the session, with `mutex` held) ---------------
  void altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& s,
                        const vision::MotionField& motion) override;
  void skylineMeasured(const core::Frame& frame, const session::SkylineSample& s) override;
  void resultReady(StreamState& st, Clock::time_point arrival);

  // ---- D/A (daemon_dac.cpp; control thread) --------------------------------------------------
  void openDac();
  void setDac(bool ok, const std::string& text);
  static std::int64_t steadyNs(Clock::time_point t);
  double dacWriteRunning_s() const;
  void writeDac(const control::ControlOutput& out);
  void dacWatchLoop(const std::stop_token& stop);
  /// The mode switch line: a rising edge asks for AUTO, a falling edge for MANUAL.
  struct ModeLine {
    std::unique_ptr<dac::ComediDigitalInput> line;
    bool level = false;
    Clock::time_point next_retry = Clock::now();
  };
  void pollModeLine(ModeLine& m, double utc_s);

  // ---- capture and pipelines (daemon_capture.cpp) --------------------------------------------
  std::unique_ptr<capture::FrameSource> openSource(StreamState& st, const std::stop_token& stop, bool reopen);
  bool readSource(StreamState& st, capture::FrameSource& source, double& last_utc, std::size_t& stale,
                  const std::stop_token& stop);
  void captureLoop(StreamState& st, const std::stop_token& stop);
  void checkStall(StreamState& st, double utc_s);
  void downLoop(const std::stop_token& stop);
  void forwardLoop(const std::stop_token& stop);

  // ---- the autopilot's attitude into the session (daemon.cpp) ---------------------------------
  [[nodiscard]] bool autopilotCompensation() const {
    return settings().attitude.mode == session::AttitudeSettings::Mode::mavlink;
  }
  void attitudeLoop(const std::stop_token& stop);

  // ---- GPS (daemon_gps.cpp) ------------------------------------------------------------------
  void warnGpsOutsideFrames(double fix_utc_s);
  void followGps(const std::vector<core::GpsFix>& fixes, bool& warned_outside);
  void gpsLoop(const std::stop_token& stop);

  // ---- control (daemon.cpp) ------------------------------------------------------------------
  control::ModeChange requestMode(control::Mode m, const std::string& from);
  void controlLoop(const std::stop_token& stop);
  void checkRecording(double utc_s);
  std::string handleCtl(ControlCommand request);

  // ---- status (daemon_status.cpp) -----------------------------------------------------------
  DaemonStatus status();
};

}  // namespace monoalt::runtime
