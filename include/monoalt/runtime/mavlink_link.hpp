// The daemon's MAVLink output (`mavlink.endpoint: udp:HOST:PORT`): HEARTBEAT at 1 Hz and one
// DISTANCE_SENSOR per valid frame pair, sent from the link's own thread so that the control path
// only hands a sample over; the frames themselves come from the pure monoalt::mavlink.
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <stop_token>
#include <string>
#include <utility>
#include <vector>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/mavlink/messages.hpp"
#include "monoalt/session/autopilot_attitude.hpp"

namespace monoalt::session {
class FlightSession;
}  // namespace monoalt::session

namespace monoalt::runtime {

struct UdpEndpoint {
  std::string host;  ///< a name, an IPv4 address, or an IPv6 address (written [::1] in the key)
  int port = 0;
};

/// Parses `udp:HOST:PORT`; nullopt with `why` set (one phrase) when it is not one.
std::optional<UdpEndpoint> parseUdpEndpoint(const std::string& text, std::string& why);

struct MavlinkConfig {
  UdpEndpoint endpoint;
  std::uint8_t system_id = 1;
  std::uint8_t component_id = mavlink::kMavCompIdPeripheral;
  double min_distance_m = 1.0;     ///< DISTANCE_SENSOR.min_distance: down.min_altitude_m
  double max_distance_m = 1000.0;  ///< DISTANCE_SENSOR.max_distance: down.max_altitude_m (at most 655.35 m)
};

/// The DISTANCE_SENSOR of one valid pair: the filtered altitude (the depth along the camera's
/// axis, which faces down: MAV_SENSOR_ROTATION_PITCH_270) in cm, min/max from the configured
/// plausible range, signal quality the share of the pair's feature blocks whose trusted vector
/// agrees with the measured direction (2..100 %: a valid pair is never "1 = invalid"), variance
/// unknown (255; ours at 30 m is already beyond the field's 6 cm). Lengths saturate at 655.35 m.
mavlink::DistanceSensor distanceSensorFor(const altitude::AltitudeSample& s, double min_distance_m,
                                          double max_distance_m, std::uint32_t time_boot_ms);

/// What the link has done, for `monoalt ctl status`.
struct MavlinkCounters {
  std::uint64_t heartbeats = 0;
  std::uint64_t distances = 0;
  std::uint64_t send_errors = 0;  ///< frames sendto refused (or the host not resolved)
  std::uint64_t dropped = 0;      ///< samples the link thread fell behind on
  std::uint64_t attitudes = 0;    ///< ATTITUDE frames received from the aircraft (mavlink.system_id)
};

/// The newest ATTITUDE the aircraft's autopilot sent back to the link's socket.
struct AttitudeReport {
  mavlink::Attitude attitude;
  std::uint8_t system_id = 0;
  std::uint8_t component_id = 0;
  std::chrono::steady_clock::time_point received;
};

/// An ATTITUDE as the session takes it, at `utc_s` (its time_boot_ms on the session's time line):
/// the one conversion live and replay share, so that a recorded bundle replays as it flew.
session::AutopilotAttitude autopilotAttitude(const mavlink::Attitude& m, double utc_s);

/// The bundle's record of the autopilot's ATTITUDE (down.attitude_compensation: mavlink), one row
/// per message given to the session: utc (its time_boot_ms on the session's line, as the daemon
/// mapped it), receive_utc, time_boot_ms, and the message's angles in radians as sent (9
/// significant digits: the float exactly), so that replay converts them as the daemon did.
inline constexpr const char* kAutopilotAttitudeFile = "autopilot_attitude.csv";
inline constexpr const char* kAutopilotAttitudeHeader = "utc,receive_utc,time_boot_ms,roll_rad,pitch_rad,yaw_rad";
std::string autopilotAttitudeRow(const mavlink::Attitude& m, double utc_s, double receive_utc_s);

/// A recorded autopilot_attitude.csv row by row; std::runtime_error naming file and line for a
/// malformed one.
struct RecordedAttitude {
  double utc_s = 0.0, receive_utc_s = 0.0;
  mavlink::Attitude attitude;
};
std::vector<RecordedAttitude> readAutopilotAttitudeCsv(const std::string& path);

/// Replay's side of down.attitude_compensation: mavlink: the recorded samples given to a session
/// as the daemon gave them, each once the time line passes its receive time, after the held
/// frames the daemon's clock would have given up on by then (FlightSession::expire).
class AutopilotAttitudeReplay {
 public:
  explicit AutopilotAttitudeReplay(std::vector<RecordedAttitude> samples) : samples_(std::move(samples)) {}
  /// The samples received before `utc_s` (the next frame's time), then expire(utc_s).
  void before(session::FlightSession& session, double utc_s);
  /// The samples left (the end of the recording).
  void rest(session::FlightSession& session);
  [[nodiscard]] std::size_t size() const { return samples_.size(); }

 private:
  std::vector<RecordedAttitude> samples_;
  std::size_t next_ = 0;
};

class MavlinkLink {
 public:
  /// Starts the link thread, which resolves the host (again every second until it resolves),
  /// opens a non-blocking UDP socket and sends. A host that does not resolve, or a send refused,
  /// is counted and warned about once, never fatal.
  explicit MavlinkLink(MavlinkConfig config);
  ~MavlinkLink();  ///< stops the thread, closes the socket
  MavlinkLink(const MavlinkLink&) = delete;
  MavlinkLink& operator=(const MavlinkLink&) = delete;

  /// Queues the DISTANCE_SENSOR of a valid pair whose frame is `age_s` old (its time_boot_ms:
  /// that time, in ms since the link started); takes a lock for a copy, never makes a system
  /// call. Invalid samples are ignored.
  void publish(const altitude::AltitudeSample& s, double age_s) noexcept;

  [[nodiscard]] MavlinkCounters counters() const;
  /// The newest ATTITUDE received on the link's socket from system mavlink.system_id (a router
  /// sends the autopilot's traffic back to the address monoalt sends from); nullopt before one.
  [[nodiscard]] std::optional<AttitudeReport> latestAttitude() const;
  /// Every ATTITUDE latestAttitude() shows, in the order received, for the attitude compensation
  /// (down.attitude_compensation: mavlink): waits for the next; nullopt once `stop` is requested.
  /// The oldest are dropped if nobody takes them.
  [[nodiscard]] std::optional<AttitudeReport> nextAttitude(const std::stop_token& stop);
  [[nodiscard]] std::string describe() const;  ///< "udp:HOST:PORT, system 1 component 158"

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace monoalt::runtime
