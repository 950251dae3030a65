// The daemon's status: gathered from its parts for `ctl status` and the operator view, and printed as text.
#include "daemon_status.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "daemon_impl.hpp"
#include "monoalt/core/statistics.hpp"
#include "monoalt/core/units.hpp"

namespace monoalt::runtime {

StreamStatus StreamState::status() {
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

std::string fmt3(double v) {
  if (!std::isfinite(v)) return "nan";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", v);
  return buf;
}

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

DaemonStatus Daemon::Impl::status() {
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
                   ": roll " + fmt3(core::kRadToDeg * a->attitude.roll_rad) + " pitch " +
                   fmt3(core::kRadToDeg * a->attitude.pitch_rad) + " deg, " +
                   fmt3(seconds(Clock::now() - a->received)) + " s ago (" + std::to_string(c.attitudes) + " received)";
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

}  // namespace monoalt::runtime
