// The MAVLink UDP link: one thread that owns the socket, sends HEARTBEAT every second and the
// DISTANCE_SENSOR frames the daemon queues; errors are counted and warned about once.
#include "monoalt/runtime/mavlink_link.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <fstream>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <stop_token>
#include <thread>

#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include "monoalt/core/units.hpp"
#include "monoalt/runtime/daemon_queues.hpp"
#include "monoalt/session/flight_session.hpp"

namespace monoalt::runtime {
namespace {

using Clock = std::chrono::steady_clock;

constexpr auto kHeartbeatPeriod = std::chrono::seconds(1);
constexpr auto kResolveRetry = std::chrono::seconds(1);
// Samples waiting for the link thread: at 30 pairs a second this is half a second of them; a
// thread further behind sends the newest.
constexpr std::size_t kQueueDepth = 16;
// The link thread looks at its socket for received frames at least this often.
constexpr auto kReceivePoll = std::chrono::milliseconds(10);
// ATTITUDE frames waiting for the daemon's attitude thread: 5 s at 50 Hz.
constexpr std::size_t kAttitudeQueueDepth = 256;
// HEARTBEAT says ACTIVE while valid pairs come at least this often, else STANDBY.
constexpr auto kActiveWithin = std::chrono::seconds(1);

std::uint16_t centimetres(double m) {
  if (!std::isfinite(m) || m <= 0) return 0;
  return static_cast<std::uint16_t>(std::min(65535.0, std::round(m * 100.0)));
}

bool allDigits(const std::string& s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

}  // namespace

std::optional<UdpEndpoint> parseUdpEndpoint(const std::string& text, std::string& why) {
  const std::string scheme = text.substr(0, text.find(':'));
  if (scheme == "serial") {
    why = "serial endpoints are not supported yet (expected udp:HOST:PORT)";
    return std::nullopt;
  }
  if (scheme != "udp" || text.size() <= 4) {
    why = "expected udp:HOST:PORT, e.g. udp:127.0.0.1:14550";
    return std::nullopt;
  }
  const std::string rest = text.substr(4);
  UdpEndpoint e;
  std::string port;
  if (rest.front() == '[') {  // [IPv6]:PORT
    const std::size_t close = rest.find(']');
    if (close == std::string::npos || close + 1 >= rest.size() || rest[close + 1] != ':') {
      why = "expected udp:[IPV6]:PORT";
      return std::nullopt;
    }
    e.host = rest.substr(1, close - 1);
    port = rest.substr(close + 2);
  } else {
    const std::size_t colon = rest.rfind(':');
    if (colon == std::string::npos) {
      why = "no port (expected udp:HOST:PORT)";
      return std::nullopt;
    }
    e.host = rest.substr(0, colon);
    port = rest.substr(colon + 1);
    if (e.host.find(':') != std::string::npos) {
      why = "an IPv6 address needs brackets: udp:[ADDRESS]:PORT";
      return std::nullopt;
    }
  }
  if (e.host.empty() || std::any_of(e.host.begin(), e.host.end(), [](char c) { return c == ' ' || c == '\t'; })) {
    why = "no host (expected udp:HOST:PORT)";
    return std::nullopt;
  }
  if (!allDigits(port) || port.size() > 5 || std::stoi(port) < 1 || std::stoi(port) > 65535) {
    why = "port must be an integer in [1, 65535]";
    return std::nullopt;
  }
  e.port = std::stoi(port);
  return e;
}

mavlink::DistanceSensor distanceSensorFor(const altitude::AltitudeSample& s, double min_distance_m,
                                          double max_distance_m, std::uint32_t time_boot_ms) {
  mavlink::DistanceSensor d;
  d.time_boot_ms = time_boot_ms;
  d.min_distance_cm = centimetres(min_distance_m);
  d.max_distance_cm = centimetres(max_distance_m);
  d.current_distance_cm = centimetres(s.altitude_m);
  d.type = mavlink::kMavDistanceSensorUnknown;
  d.orientation = mavlink::kMavSensorRotationPitch270;
  d.covariance_cm2 = mavlink::kCovarianceUnknown;
  // Direction vectors are the trusted vectors that agree with the measured direction (SPEC
  // section 3, step 6): their share of the feature blocks is how much of the image the
  // measurement rests on. A valid direction needs >= 2 in 7 of 8 sectors, so it is >= 10 % of
  // 140 blocks; never 0 (unknown) or 1 (invalid) for a pair that is valid.
  const double share = s.feature_blocks > 0 ? static_cast<double>(s.direction_blocks) / s.feature_blocks : 0.0;
  d.signal_quality_pct = static_cast<std::uint8_t>(std::clamp(std::round(100.0 * share), 2.0, 100.0));
  return d;
}

session::AutopilotAttitude autopilotAttitude(const mavlink::Attitude& m, double utc_s) {
  return {utc_s, core::kRadToDeg * static_cast<double>(m.roll_rad), core::kRadToDeg * static_cast<double>(m.pitch_rad),
          core::kRadToDeg * static_cast<double>(m.yaw_rad)};
}

std::string autopilotAttitudeRow(const mavlink::Attitude& m, double utc_s, double receive_utc_s) {
  char row[256];
  std::snprintf(row, sizeof row, "%.9f,%.9f,%u,%.9g,%.9g,%.9g", utc_s, receive_utc_s, m.time_boot_ms,
                static_cast<double>(m.roll_rad), static_cast<double>(m.pitch_rad), static_cast<double>(m.yaw_rad));
  return row;
}

std::vector<RecordedAttitude> readAutopilotAttitudeCsv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<RecordedAttitude> out;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (number == 1) {
      if (line != kAutopilotAttitudeHeader) {
        throw std::runtime_error(path + ":1: expected the header " + std::string(kAutopilotAttitudeHeader));
      }
      continue;
    }
    if (line.empty()) continue;
    RecordedAttitude r;
    unsigned boot = 0;
    char tail = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%u,%f,%f,%f%c", &r.utc_s, &r.receive_utc_s, &boot, &r.attitude.roll_rad,
                    &r.attitude.pitch_rad, &r.attitude.yaw_rad, &tail) != 6) {
      throw std::runtime_error(path + ":" + std::to_string(number) + ": expected " + kAutopilotAttitudeHeader);
    }
    r.attitude.time_boot_ms = boot;
    out.push_back(r);
  }
  return out;
}

void AutopilotAttitudeReplay::before(session::FlightSession& session, double utc_s) {
  for (; next_ < samples_.size() && samples_[next_].receive_utc_s < utc_s; ++next_) {
    const RecordedAttitude& r = samples_[next_];
    session.expire(r.receive_utc_s);
    session.onAutopilotAttitude(autopilotAttitude(r.attitude, r.utc_s));
  }
  session.expire(utc_s);
}

void AutopilotAttitudeReplay::rest(session::FlightSession& session) {
  before(session, std::numeric_limits<double>::infinity());
}

struct MavlinkLink::Impl {
  MavlinkConfig config;
  Clock::time_point boot = Clock::now();
  std::string text;

  mutable std::mutex mutex;  // guards the fields down to `counters`
  std::condition_variable_any wake;
  std::deque<mavlink::DistanceSensor> queue;
  Clock::time_point last_valid{};
  bool any_valid = false;
  MavlinkCounters counters;
  std::optional<AttitudeReport> attitude;
  /// Every ATTITUDE received, for the attitude compensation (nextAttitude); its own lock.
  DropOldestQueue<AttitudeReport> attitudes{kAttitudeQueueDepth};

  // The link thread's alone.
  int fd = -1;
  sockaddr_storage address{};
  socklen_t address_length = 0;
  Clock::time_point next_resolve{};
  std::uint8_t sequence = 0;
  bool warned = false;
  std::jthread thread;

  void warnOnce(const std::string& what) {
    if (warned) return;
    warned = true;
    spdlog::warn("mavlink {}: {}; further errors are only counted (monoalt ctl status)", text, what);
  }

  void resolve() {
    next_resolve = Clock::now() + kResolveRetry;
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_DGRAM;
    hints.ai_flags = AI_NUMERICSERV;
    addrinfo* found = nullptr;
    const std::string port = std::to_string(config.endpoint.port);
    const int rc = getaddrinfo(config.endpoint.host.c_str(), port.c_str(), &hints, &found);
    if (rc != 0 || found == nullptr) {
      warnOnce(std::string("cannot resolve host '") + config.endpoint.host + "': " + gai_strerror(rc) +
               " (mavlink.endpoint); retrying every 1 s");
      return;
    }
    const int s = socket(found->ai_family, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
    if (s < 0) {
      warnOnce(std::string("cannot open a UDP socket: ") + std::strerror(errno));
    } else {
      fd = s;
      std::memcpy(&address, found->ai_addr, found->ai_addrlen);
      address_length = found->ai_addrlen;
      spdlog::info("mavlink: sending HEARTBEAT and DISTANCE_SENSOR to {}", text);
    }
    freeaddrinfo(found);
  }

  /// Sends one frame; true when the kernel took it.
  bool send(const std::vector<std::uint8_t>& frame) {
    bool ok = false;
    if (fd >= 0) {
      const ssize_t n = sendto(fd, frame.data(), frame.size(), MSG_DONTWAIT | MSG_NOSIGNAL,
                               reinterpret_cast<const sockaddr*>(&address), address_length);
      ok = n == static_cast<ssize_t>(frame.size());
      if (!ok) warnOnce(std::string("sendto: ") + (n < 0 ? std::strerror(errno) : "short write"));
    }
    if (!ok) {
      std::lock_guard lock(mutex);
      ++counters.send_errors;
    }
    return ok;
  }

  mavlink::Sender next() { return {config.system_id, config.component_id, sequence++}; }

  /// Reads every datagram waiting on the socket; keeps the aircraft's newest ATTITUDE.
  void receive() {
    if (fd < 0) return;
    std::uint8_t buf[2048];
    for (;;) {
      const ssize_t n = recv(fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n <= 0) return;  // nothing more (EAGAIN), or an ICMP error of an earlier send: ignored
      const auto at = Clock::now();
      for (const mavlink::Frame& f : mavlink::decodeAll(std::span(buf, static_cast<std::size_t>(n))).frames) {
        if (f.system_id != config.system_id || f.component_id == config.component_id) continue;
        if (const std::optional<mavlink::Attitude> a = mavlink::decodeAttitude(f)) {
          std::lock_guard lock(mutex);
          attitude = AttitudeReport{*a, f.system_id, f.component_id, at};
          ++counters.attitudes;
          attitudes.push(*attitude);
        }
      }
    }
  }

  void loop(const std::stop_token& stop) {
    auto next_heartbeat = Clock::now();
    while (!stop.stop_requested()) {
      std::deque<mavlink::DistanceSensor> batch;
      bool active = false;
      {
        std::unique_lock lock(mutex);
        wake.wait_until(lock, stop, std::min(next_heartbeat, Clock::now() + kReceivePoll),
                        [&] { return !queue.empty(); });
        if (stop.stop_requested()) return;
        batch.swap(queue);
        active = any_valid && Clock::now() - last_valid <= kActiveWithin;
      }
      if (fd < 0 && Clock::now() >= next_resolve) resolve();
      receive();
      for (const mavlink::DistanceSensor& d : batch) {
        if (send(mavlink::encode(d, next()))) {
          std::lock_guard lock(mutex);
          ++counters.distances;
        }
      }
      const auto now = Clock::now();
      if (now >= next_heartbeat) {
        mavlink::Heartbeat h;
        h.system_status = active ? mavlink::kMavStateActive : mavlink::kMavStateStandby;
        if (send(mavlink::encode(h, next()))) {
          std::lock_guard lock(mutex);
          ++counters.heartbeats;
        }
        next_heartbeat += kHeartbeatPeriod;
        if (next_heartbeat <= now) next_heartbeat = now + kHeartbeatPeriod;  // behind: no burst
      }
    }
  }
};

MavlinkLink::MavlinkLink(MavlinkConfig config) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.config = std::move(config);
  const bool v6 = m.config.endpoint.host.find(':') != std::string::npos;
  m.text = "udp:" + (v6 ? "[" + m.config.endpoint.host + "]" : m.config.endpoint.host) + ":" +
           std::to_string(m.config.endpoint.port) + ", system " + std::to_string(m.config.system_id) + " component " +
           std::to_string(m.config.component_id);
  m.thread = std::jthread([this](std::stop_token st) { impl_->loop(st); });
}

MavlinkLink::~MavlinkLink() {
  impl_->thread.request_stop();
  impl_->wake.notify_all();
  if (impl_->thread.joinable()) impl_->thread.join();
  if (impl_->fd >= 0) close(impl_->fd);
}

void MavlinkLink::publish(const altitude::AltitudeSample& s, double age_s) noexcept {
  if (!s.valid || !std::isfinite(s.altitude_m)) return;
  Impl& m = *impl_;
  const auto now = Clock::now();
  const double ms = 1e3 * std::chrono::duration<double>(now - m.boot).count() - 1e3 * std::max(0.0, age_s);
  const auto time_boot_ms = static_cast<std::uint32_t>(std::clamp(std::round(ms), 0.0, 4294967295.0));
  const mavlink::DistanceSensor d =
      distanceSensorFor(s, m.config.min_distance_m, m.config.max_distance_m, time_boot_ms);
  {
    std::lock_guard lock(m.mutex);
    if (m.queue.size() >= kQueueDepth) {
      m.queue.pop_front();
      ++m.counters.dropped;
    }
    m.queue.push_back(d);
    m.last_valid = now;
    m.any_valid = true;
  }
  m.wake.notify_all();
}

MavlinkCounters MavlinkLink::counters() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->counters;
}

std::optional<AttitudeReport> MavlinkLink::latestAttitude() const {
  std::lock_guard lock(impl_->mutex);
  return impl_->attitude;
}

std::optional<AttitudeReport> MavlinkLink::nextAttitude(const std::stop_token& stop) {
  return impl_->attitudes.pop(stop);
}

std::string MavlinkLink::describe() const { return impl_->text; }

}  // namespace monoalt::runtime
