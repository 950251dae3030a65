// The MAVLink output at the daemon's edge: the mavlink.* keys, the DISTANCE_SENSOR of a valid
// pair, and the link thread's frames as a receiver on a loopback UDP socket sees them.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <stdexcept>
#include <stop_token>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include "monoalt/mavlink/messages.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/runtime/settings.hpp"

namespace monoalt::runtime {
namespace {

using namespace std::chrono_literals;

TEST(MavlinkEndpoint, ParsesUdpHostPortAndRefusesTheRestSayingWhy) {
  struct Row {
    std::string text;
    std::string host;  // empty: refused
    int port;
    std::string why;
  };
  const std::vector<Row> rows = {
      {"udp:127.0.0.1:14550", "127.0.0.1", 14550, ""},
      {"udp:localhost:1", "localhost", 1, ""},
      {"udp:gcs.local:65535", "gcs.local", 65535, ""},
      {"udp:[::1]:14550", "::1", 14550, ""},
      {"udp:127.0.0.1", "", 0, "no port"},
      {"udp::14550", "", 0, "no host"},
      {"udp:127.0.0.1:0", "", 0, "port must be an integer in [1, 65535]"},
      {"udp:127.0.0.1:65536", "", 0, "port must be an integer in [1, 65535]"},
      {"udp:127.0.0.1:14550x", "", 0, "port must be an integer in [1, 65535]"},
      {"udp:127.0.0.1:-5", "", 0, "port must be an integer in [1, 65535]"},
      {"udp:::1:14550", "", 0, "an IPv6 address needs brackets"},
      {"udp:[::1]14550", "", 0, "expected udp:[IPV6]:PORT"},
      {"tcp:127.0.0.1:5760", "", 0, "expected udp:HOST:PORT"},
      {"127.0.0.1:14550", "", 0, "expected udp:HOST:PORT"},
      {"udp:", "", 0, "expected udp:HOST:PORT"},
      {"serial:/dev/ttyUSB0:57600", "", 0, "serial endpoints are not supported yet"},
  };
  for (const Row& r : rows) {
    SCOPED_TRACE(r.text);
    std::string why;
    const std::optional<UdpEndpoint> e = parseUdpEndpoint(r.text, why);
    if (r.host.empty()) {
      EXPECT_FALSE(e.has_value());
      EXPECT_NE(why.find(r.why), std::string::npos) << why;
    } else {
      ASSERT_TRUE(e.has_value()) << why;
      EXPECT_EQ(e->host, r.host);
      EXPECT_EQ(e->port, r.port);
    }
  }
}

TEST(MavlinkSettings, OffByDefaultAndABadEndpointIsAConfigErrorNamingTheKey) {
  EXPECT_FALSE(mavlinkConfig(SettingsLoader().load()).has_value());
  SettingsLoader bad;
  bad.addYaml("mavlink:\n  endpoint: udp:127.0.0.1\n", "test.yaml");
  try {
    (void)bad.load();
    ADD_FAILURE() << "a bad mavlink.endpoint was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "test.yaml: key 'mavlink.endpoint': no port (expected udp:HOST:PORT), got 'udp:127.0.0.1'");
  }
  SettingsLoader good;
  good.addOverride("mavlink.endpoint=udp:10.0.0.2:14560");
  good.addOverride("mavlink.component_id=191");
  good.addOverride("down.max_altitude_m=120");
  const std::optional<MavlinkConfig> c = mavlinkConfig(good.load());
  ASSERT_TRUE(c.has_value());
  EXPECT_EQ(c->endpoint.host, "10.0.0.2");
  EXPECT_EQ(c->endpoint.port, 14560);
  EXPECT_EQ(c->system_id, 1);
  EXPECT_EQ(c->component_id, 191);
  EXPECT_DOUBLE_EQ(c->min_distance_m, 1.0);
  EXPECT_DOUBLE_EQ(c->max_distance_m, 120.0);
}

altitude::AltitudeSample validSample(double altitude_m, int feature_blocks, int direction_blocks) {
  altitude::AltitudeSample s;
  s.valid = true;
  s.altitude_m = altitude_m;
  s.feature_blocks = feature_blocks;
  s.direction_blocks = direction_blocks;
  return s;
}

TEST(MavlinkDistance, CentimetresFacingDownWithTheConfiguredRangeAndTheShareOfAgreeingBlocks) {
  struct Row {
    double altitude_m, min_m, max_m;
    int feature, direction;
    int current_cm, min_cm, max_cm, quality;
  };
  const std::vector<Row> rows = {
      {30.004, 1.0, 1000.0, 140, 91, 3000, 100, 65535, 65},  // 1000 m does not fit: saturates
      {30.126, 1.0, 120.0, 140, 140, 3013, 100, 12000, 100},
      {15.0, 0.5, 60.0, 100, 14, 1500, 50, 6000, 14},
      {700.0, 1.0, 1000.0, 140, 1, 65535, 100, 65535, 2},  // never "1 = invalid" for a valid pair
      {2.0, 0.0, 655.35, 0, 0, 200, 0, 65535, 2},
  };
  for (const Row& r : rows) {
    SCOPED_TRACE(r.altitude_m);
    const mavlink::DistanceSensor d =
        distanceSensorFor(validSample(r.altitude_m, r.feature, r.direction), r.min_m, r.max_m, 777);
    EXPECT_EQ(d.time_boot_ms, 777U);
    EXPECT_EQ(d.current_distance_cm, r.current_cm);
    EXPECT_EQ(d.min_distance_cm, r.min_cm);
    EXPECT_EQ(d.max_distance_cm, r.max_cm);
    EXPECT_EQ(d.signal_quality_pct, r.quality);
    EXPECT_EQ(d.orientation, 25);  // MAV_SENSOR_ROTATION_PITCH_270: downward
    EXPECT_EQ(d.type, 4);          // MAV_DISTANCE_SENSOR_UNKNOWN
    EXPECT_EQ(d.covariance_cm2, 255);
  }
}

/// A UDP socket on a free loopback port.
class Receiver {
 public:
  Receiver() {
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    socklen_t n = sizeof a;
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
  }
  ~Receiver() { close(fd_); }
  Receiver(const Receiver&) = delete;
  Receiver& operator=(const Receiver&) = delete;
  [[nodiscard]] int port() const { return port_; }

  /// Waits for one datagram and returns where it came from (the link's own socket).
  sockaddr_in source(std::chrono::milliseconds timeout) {
    sockaddr_in from{};
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout.count())) > 0) {
      std::uint8_t buf[2048];
      socklen_t n = sizeof from;
      recvfrom(fd_, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &n);
    }
    return from;
  }
  void sendTo(const sockaddr_in& to, const std::vector<std::uint8_t>& bytes) {
    EXPECT_EQ(sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to),
              static_cast<ssize_t>(bytes.size()));
  }

  /// Frames received until `count` have come or `timeout` passes.
  std::vector<mavlink::Frame> receive(std::size_t count, std::chrono::milliseconds timeout) {
    std::vector<mavlink::Frame> out;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (out.size() < count && std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      std::uint8_t buf[2048];
      const ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) continue;
      const mavlink::Decoded d = mavlink::decodeAll(std::span(buf, static_cast<std::size_t>(n)));
      EXPECT_EQ(d.bad_frames, 0U);
      EXPECT_EQ(d.frames.size(), 1U) << "one frame per datagram";
      out.insert(out.end(), d.frames.begin(), d.frames.end());
    }
    return out;
  }

 private:
  int fd_ = -1;
  int port_ = 0;
};

TEST(MavlinkLink, SendsAHeartbeatAtOnceThenEverySecondAndADistancePerValidSample) {
  Receiver rx;
  MavlinkConfig c;
  c.endpoint = {"127.0.0.1", rx.port()};
  c.system_id = 7;
  c.component_id = 158;
  c.min_distance_m = 1.0;
  c.max_distance_m = 120.0;
  const auto start = std::chrono::steady_clock::now();
  MavlinkLink link(c);
  const std::vector<mavlink::Frame> first = rx.receive(1, 2000ms);
  ASSERT_EQ(first.size(), 1U);
  EXPECT_LT(std::chrono::steady_clock::now() - start, 500ms);
  const auto hb = mavlink::decodeHeartbeat(first[0]);
  ASSERT_TRUE(hb.has_value());
  EXPECT_EQ(hb->type, mavlink::kMavTypeOnboardController);
  EXPECT_EQ(hb->autopilot, mavlink::kMavAutopilotInvalid);
  EXPECT_EQ(hb->system_status, mavlink::kMavStateStandby);  // no valid pair yet
  EXPECT_EQ(first[0].system_id, 7);
  EXPECT_EQ(first[0].component_id, 158);

  // Halfway to the second heartbeat: it then comes 0.5 s after the pairs, well within the second
  // that keeps the link ACTIVE (pairs sent right after the first heartbeat were ~1.0 s old at the
  // second, ACTIVE or not by the scheduler's whim).
  std::this_thread::sleep_until(start + 500ms);
  altitude::AltitudeSample invalid;
  invalid.altitude_m = 31.0;  // not valid: never sent
  link.publish(invalid, 0.0);
  link.publish(validSample(30.25, 140, 70), 0.010);
  link.publish(validSample(30.5, 140, 140), 0.010);
  // Then the second heartbeat, about a second after the first, now ACTIVE.
  const std::vector<mavlink::Frame> rest = rx.receive(3, 2500ms);
  ASSERT_EQ(rest.size(), 3U);
  const auto d0 = mavlink::decodeDistanceSensor(rest[0]);
  const auto d1 = mavlink::decodeDistanceSensor(rest[1]);
  ASSERT_TRUE(d0.has_value() && d1.has_value());
  EXPECT_EQ(d0->current_distance_cm, 3025);
  EXPECT_EQ(d0->signal_quality_pct, 50);
  EXPECT_EQ(d1->current_distance_cm, 3050);
  EXPECT_EQ(d1->max_distance_cm, 12000);
  EXPECT_LE(d0->time_boot_ms, d1->time_boot_ms);
  const auto hb2 = mavlink::decodeHeartbeat(rest[2]);
  ASSERT_TRUE(hb2.has_value());
  EXPECT_EQ(hb2->system_status, mavlink::kMavStateActive);
  // One sequence over every message of the component.
  EXPECT_EQ(rest[0].sequence, static_cast<std::uint8_t>(first[0].sequence + 1));
  EXPECT_EQ(rest[1].sequence, static_cast<std::uint8_t>(first[0].sequence + 2));
  EXPECT_EQ(rest[2].sequence, static_cast<std::uint8_t>(first[0].sequence + 3));
  // The sender counts a message after its sendto returns: the datagram may be read first.
  MavlinkCounters n = link.counters();
  for (const auto until = std::chrono::steady_clock::now() + 1s;
       n.heartbeats < 2 && std::chrono::steady_clock::now() < until; n = link.counters()) {
    std::this_thread::sleep_for(1ms);
  }
  EXPECT_EQ(n.heartbeats, 2U);
  EXPECT_EQ(n.distances, 2U);
  EXPECT_EQ(n.send_errors, 0U);
  EXPECT_EQ(link.describe(), "udp:127.0.0.1:" + std::to_string(rx.port()) + ", system 7 component 158");
}

TEST(MavlinkLink, RefusedSendsAreCountedNeverFatalAndPublishDoesNotWait) {
  // The limited broadcast address without SO_BROADCAST: every sendto fails (EACCES).
  MavlinkConfig c;
  c.endpoint = {"255.255.255.255", 14550};
  MavlinkLink link(c);
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 1000; ++i) link.publish(validSample(30.0, 140, 100), 0.0);
  const auto publish_time = std::chrono::steady_clock::now() - t0;
  EXPECT_LT(publish_time, 100ms);  // 1000 hand-overs; a send each would still be far below, a block not
  std::this_thread::sleep_for(300ms);
  const MavlinkCounters n = link.counters();
  EXPECT_GT(n.send_errors, 0U);
  EXPECT_EQ(n.distances, 0U);
  EXPECT_EQ(n.heartbeats, 0U);
  EXPECT_EQ(n.send_errors + n.dropped, 1001U);  // the first heartbeat, and every sample sent or dropped
}

TEST(MavlinkLink, KeepsTheAircraftsNewestAttitudeSentBackToItsSocket) {
  Receiver autopilot;  // stands in for the router: answers to the address the link sends from
  MavlinkConfig c;
  c.endpoint = {"127.0.0.1", autopilot.port()};
  c.system_id = 3;
  MavlinkLink link(c);
  const sockaddr_in link_address = autopilot.source(2000ms);  // its first HEARTBEAT
  ASSERT_NE(link_address.sin_port, 0);
  EXPECT_FALSE(link.latestAttitude().has_value());
  mavlink::Attitude a{1000, 0.05F, -0.02F, 1.0F, 0.0F, 0.0F, 0.0F};
  autopilot.sendTo(link_address, mavlink::encode(a, {3, 1, 0}));
  a.roll_rad = 0.1F;
  a.time_boot_ms = 1100;
  // Two frames in one datagram, as ArduPilot packs them; then others the link must not take.
  std::vector<std::uint8_t> two = mavlink::encode(mavlink::Heartbeat{}, {3, 1, 1});
  const std::vector<std::uint8_t> second = mavlink::encode(a, {3, 1, 2});
  two.insert(two.end(), second.begin(), second.end());
  autopilot.sendTo(link_address, two);
  autopilot.sendTo(link_address, mavlink::encode(mavlink::Attitude{1200, 0.9F}, {4, 1, 0}));    // another aircraft
  autopilot.sendTo(link_address, mavlink::encode(mavlink::Attitude{1300, 0.8F}, {3, 158, 0}));  // our own id
  std::this_thread::sleep_for(200ms);
  const std::optional<AttitudeReport> got = link.latestAttitude();
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(got->system_id, 3);
  EXPECT_EQ(got->component_id, 1);
  EXPECT_EQ(got->attitude.time_boot_ms, 1100U);
  EXPECT_FLOAT_EQ(got->attitude.roll_rad, 0.1F);
  EXPECT_FLOAT_EQ(got->attitude.pitch_rad, -0.02F);
  EXPECT_EQ(link.counters().attitudes, 2U);
  // And every one of them, in order, for the attitude compensation.
  std::stop_source stop;
  const std::optional<AttitudeReport> first = link.nextAttitude(stop.get_token());
  const std::optional<AttitudeReport> next = link.nextAttitude(stop.get_token());
  ASSERT_TRUE(first && next);
  EXPECT_EQ(first->attitude.time_boot_ms, 1000U);
  EXPECT_EQ(next->attitude.time_boot_ms, 1100U);
  EXPECT_LE(first->received, next->received);
  stop.request_stop();
  EXPECT_FALSE(link.nextAttitude(stop.get_token()).has_value());
}

TEST(MavlinkSettings, AutopilotAttitudeCompensationNeedsTheLink) {
  SettingsLoader alone;
  alone.addOverride("down.attitude_compensation=mavlink");
  const Settings s = alone.load();
  EXPECT_EQ(s.attitude.mode, AttitudeSettings::Mode::mavlink);
  try {
    (void)mavlinkConfig(s);
    ADD_FAILURE() << "down.attitude_compensation: mavlink was accepted without mavlink.endpoint";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()),
              "down.attitude_compensation: mavlink needs mavlink.endpoint (the link the autopilot's ATTITUDE comes "
              "back on)");
  }
  SettingsLoader with_link;
  with_link.addOverride("down.attitude_compensation=mavlink");
  with_link.addOverride("mavlink.endpoint=udp:127.0.0.1:14550");
  EXPECT_TRUE(mavlinkConfig(with_link.load()).has_value());
}

TEST(AutopilotAttitudeCsv, ARowReadsBackAsTheDaemonGaveIt) {
  // Replay must give the session the very numbers the daemon did: the mapped time and the float
  // angles exactly, so that the rotation removed is the same bit for bit.
  const mavlink::Attitude a{4294967, 0.123456789F, -0.0000123F, -3.14159F, 0.0F, 0.0F, 0.0F};
  const double utc_s = 1780000001.0216432, receive_utc_s = 1780000001.0271234;
  const std::string path = ::testing::TempDir() + "autopilot_attitude_roundtrip.csv";
  {
    std::ofstream out(path);
    out << kAutopilotAttitudeHeader << "\n" << autopilotAttitudeRow(a, utc_s, receive_utc_s) << "\n";
  }
  const std::vector<RecordedAttitude> rows = readAutopilotAttitudeCsv(path);
  ASSERT_EQ(rows.size(), 1U);
  EXPECT_EQ(rows[0].utc_s, utc_s);
  EXPECT_EQ(rows[0].receive_utc_s, receive_utc_s);
  EXPECT_EQ(rows[0].attitude.time_boot_ms, a.time_boot_ms);
  EXPECT_EQ(rows[0].attitude.roll_rad, a.roll_rad);
  EXPECT_EQ(rows[0].attitude.pitch_rad, a.pitch_rad);
  EXPECT_EQ(rows[0].attitude.yaw_rad, a.yaw_rad);
  {
    std::ofstream out(path);
    out << kAutopilotAttitudeHeader << "\n1780000001.0,1780000001.0,12,0.1,0.2\n";
  }
  try {
    (void)readAutopilotAttitudeCsv(path);
    ADD_FAILURE() << "a short row was read";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), path + ":2: expected " + kAutopilotAttitudeHeader);
  }
}

}  // namespace
}  // namespace monoalt::runtime
