// The live GCS daemon (`monoalt run`): one thread per capture card, one per pipeline, one for
// the GPS, one control loop and the ctl socket; the same pure pipelines and supervisor as replay.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "monoalt/control/supervisor.hpp"
#include "monoalt/core/frame.hpp"
#include "monoalt/session/forward_pipeline.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::runtime {

struct DaemonOptions {
  Settings settings;
  std::string record_dir;        ///< empty: no recording
  std::string flight_yaml_text;  ///< camera keys written into the recording's flight.yaml
  bool keep_view_frames = false; ///< keep the latest frames and overlays for the operator view
};

struct StreamStatus {
  std::string name;           ///< "down" / "forward"
  std::string source;         ///< describe() of the source, or "none"
  bool up = false;            ///< frames arriving
  double fps = 0.0;           ///< arrival rate over the last second
  std::uint64_t frames = 0;
  std::uint64_t drops = 0;    ///< dropped between capture and pipeline (queue full)
  std::uint64_t record_drops = 0;
  double latency_median_ms = 0.0;  ///< frame arrival to D/A write
  double latency_p99_ms = 0.0;
  std::size_t latency_count = 0;
};

struct DaemonStatus {
  double utc_s = 0.0;
  control::Mode mode = control::Mode::manual;
  double target_altitude_m = 0.0;
  double altitude_m = 0.0;         ///< latest valid (filtered) altitude, NaN if none
  double altitude_age_s = 0.0;
  std::string altitude_reason;     ///< why the last pair had no altitude
  double roll_deg = 0.0;           ///< latest valid skyline roll, NaN if none
  double pitch_v = 2.5, roll_v = 2.5;
  bool pitch_failsafe = false, roll_failsafe = false;
  std::string dac;                 ///< describe() or the open error
  bool dac_ok = false;
  std::size_t dac_write_failures = 0;  ///< writes that failed (each: MANUAL, the D/A reopened)
  std::string dac_last_failure;        ///< the last one's error
  std::string gps_state;           ///< "fix", "no fix", "silent", "lost", "connecting"
  double gps_speed_mps = 0.0;
  std::size_t gps_fixes = 0;
  StreamStatus down, forward;
  std::vector<std::string> alarms;
  std::string recording;           ///< bundle directory or ""
  std::string mavlink;             ///< the link and its counters, or "" (off)
};

/// `monoalt ctl status` text: one "key: value" line each.
std::string formatStatus(const DaemonStatus& s);

/// What the operator view draws.
struct ViewState {
  core::Frame down, forward;
  vision::MotionField motion;
  bool has_motion = false;
  int down_row_scale = 2;
  session::SkylineSample skyline;
  bool has_skyline = false;
  cv::Point2d forward_principal_point_px{319.5, 239.5};
  DaemonStatus status;
};

class Daemon {
public:
  explicit Daemon(DaemonOptions options);
  ~Daemon();  ///< stop()
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  /// Opens what it can and starts every thread. A device that cannot be opened is an alarm and
  /// is retried; only a recording directory or ctl socket that cannot be created is fatal
  /// (std::runtime_error, one line).
  void start();
  /// Stops every thread, writes neutral 2.5 V on both outputs, finishes the recording. Idempotent.
  void stop() noexcept;

  /// AUTO is refused, with the reason, without a GPS fix, a valid altitude or D/A outputs.
  control::ModeChange requestMode(control::Mode mode);
  [[nodiscard]] DaemonStatus status() const;
  [[nodiscard]] ViewState view() const;
  /// A thread met an error it cannot recover from (the daemon should stop, exit non-zero).
  [[nodiscard]] std::string fatalError() const;
  /// The session clock (playback time for file sources, system UTC for capture cards).
  [[nodiscard]] double nowUtc() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace monoalt::runtime
