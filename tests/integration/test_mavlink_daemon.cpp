// The daemon's MAVLink output end to end: `monoalt run --headless --from-bundle` on a simulated
// flight (file-backed capture, the bundle's NMEA log on the recorded clock) with mavlink.endpoint
// pointing at a UDP socket of this test on loopback. What arrives is what an autopilot would get:
// HEARTBEAT once a second, and one DISTANCE_SENSOR per valid pair, equal to the pair the daemon
// recorded in live/altitude.csv.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <string>
#include <thread>
#include <vector>

#include "monoalt/mavlink/messages.hpp"
#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"
#include "support/udp_collector.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

std::string ctlStatus(const std::string& socket) { return runMonoalt("ctl --socket '" + socket + "' status").output; }

TEST(MavlinkDaemon, SendsHeartbeatsEverySecondAndADistanceSensorPerValidPair) {
  const std::string dir = scratchDir("mavlink_daemon");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  const CommandResult sim =
      runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") + "' --out '" +
                 flight + "' --altitude 30 --speed 12 --duration 6 --seed 11 --codec h264");
  ASSERT_EQ(sim.exit_code, 0) << sim.output;

  UdpCollector rx;
  const auto start = Clock::now();
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log", "--set",
       "down.max_altitude_m=200", "--set", "mavlink.endpoint=udp:127.0.0.1:" + std::to_string(rx.port())},
      log);
  // The recorded video plays in real time; its end is an alarm.
  std::string status;
  while (Clock::now() - start < 40s) {
    status = ctlStatus(socket);
    if (status.find("end of the recorded video") != std::string::npos) break;
    std::this_thread::sleep_for(200ms);
  }
  ASSERT_NE(status.find("end of the recorded video"), std::string::npos) << status << readFile(log);
  // The autopilot's ATTITUDE, as a router sends it back to the address monoalt sends from.
  ASSERT_TRUE(rx.reply(mavlink::encode(mavlink::Attitude{4242, 0.1F, -0.05F, 0.0F, 0.0F, 0.0F, 0.0F}, {1, 1, 0})));
  std::this_thread::sleep_for(1500ms);  // one more heartbeat after the last pair
  status = ctlStatus(socket);
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  rx.stop();
  EXPECT_EQ(rx.badFrames(), 0U);

  std::vector<Received> heartbeats;
  std::vector<mavlink::DistanceSensor> distances;
  std::uint8_t expected_sequence = 0;
  bool first = true;
  for (const Received& r : rx.frames()) {
    EXPECT_EQ(r.frame.system_id, 1);
    EXPECT_EQ(r.frame.component_id, 158);
    if (!first) {
      EXPECT_EQ(r.frame.sequence, expected_sequence) << "a frame lost or out of order";
    }
    first = false;
    expected_sequence = static_cast<std::uint8_t>(r.frame.sequence + 1);
    if (const auto h = mavlink::decodeHeartbeat(r.frame)) {
      EXPECT_EQ(h->type, mavlink::kMavTypeOnboardController);
      EXPECT_EQ(h->autopilot, mavlink::kMavAutopilotInvalid);
      EXPECT_EQ(h->mavlink_version, 3);
      heartbeats.push_back(r);
    } else if (const auto d = mavlink::decodeDistanceSensor(r.frame)) {
      distances.push_back(*d);
    } else {
      ADD_FAILURE() << "unexpected message " << r.frame.message_id;
    }
  }

  // HEARTBEAT at 1 Hz for the whole run (>= 7 s: 6 s of video, 1.5 s after).
  ASSERT_GE(heartbeats.size(), 7U) << readFile(log);
  double min_gap_s = 1e9, max_gap_s = 0.0;
  for (std::size_t i = 1; i < heartbeats.size(); ++i) {
    const double gap_s = std::chrono::duration<double>(heartbeats[i].at - heartbeats[i - 1].at).count();
    EXPECT_NEAR(gap_s, 1.0, 0.25) << "heartbeat " << i;
    min_gap_s = std::min(min_gap_s, gap_s);
    max_gap_s = std::max(max_gap_s, gap_s);
  }
  std::printf("%zu heartbeats, gaps %.3f..%.3f s; %zu DISTANCE_SENSOR\n", heartbeats.size(), min_gap_s, max_gap_s,
              rx.frames().size() - heartbeats.size());
  EXPECT_EQ(mavlink::decodeHeartbeat(heartbeats.back().frame)->system_status, mavlink::kMavStateStandby)
      << "no valid pair for 1.5 s: standby";
  bool active = false;
  for (const Received& h : heartbeats)
    active |= mavlink::decodeHeartbeat(h.frame)->system_status == mavlink::kMavStateActive;
  EXPECT_TRUE(active);

  // One DISTANCE_SENSOR per valid pair the daemon recorded, in order, with its altitude.
  auto live = readCsvColumns(rec + "/live/altitude.csv");
  std::vector<std::size_t> valid_rows;
  for (std::size_t i = 0; i < live["valid"].size(); ++i) {
    if (live["valid"][i] == 1.0) valid_rows.push_back(i);
  }
  ASSERT_GT(valid_rows.size(), 100U) << "6 s at 30 fps";
  ASSERT_EQ(distances.size(), valid_rows.size());
  for (std::size_t k = 0; k < distances.size(); ++k) {
    const std::size_t i = valid_rows[k];
    const mavlink::DistanceSensor& d = distances[k];
    SCOPED_TRACE("frame " + std::to_string(static_cast<int>(live["frame"][i])));
    EXPECT_NEAR(d.current_distance_cm, 100.0 * live["altitude_m"][i], 0.51);  // the CSV's decimals
    EXPECT_EQ(d.min_distance_cm, 100);                                        // down.min_altitude_m
    EXPECT_EQ(d.max_distance_cm, 20000);                                      // down.max_altitude_m=200
    EXPECT_EQ(d.orientation, mavlink::kMavSensorRotationPitch270);
    const double share = live["direction_blocks"][i] / live["feature_blocks"][i];
    EXPECT_EQ(d.signal_quality_pct, static_cast<int>(std::round(100.0 * share)));
    if (k > 0) {
      EXPECT_GE(d.time_boot_ms, distances[k - 1].time_boot_ms);
    }
  }
  // Centimetres of a 30 m flight (the live altitude of single pairs scatters a few per cent).
  std::vector<double> cm;
  for (const auto& d : distances) cm.push_back(d.current_distance_cm);
  std::nth_element(cm.begin(), cm.begin() + static_cast<std::ptrdiff_t>(cm.size() / 2), cm.end());
  EXPECT_NEAR(cm[cm.size() / 2], 3000.0, 3000.0 * 0.02);
  EXPECT_NE(status.find("mavlink: udp:127.0.0.1:" + std::to_string(rx.port()) + ", system 1 component 158, "),
            std::string::npos)
      << status;
  EXPECT_NE(status.find(std::to_string(distances.size()) + " distances, 0 send errors"), std::string::npos) << status;
  EXPECT_NE(status.find("; ATTITUDE from 1/1: roll 5.730 pitch -2.865 deg, "), std::string::npos) << status;
}

TEST(MavlinkDaemon, ABadEndpointIsAOneLineConfigErrorNamingTheKey) {
  const CommandResult r = runMonoalt("run --headless --set mavlink.endpoint=udp:127.0.0.1");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("--set: key 'mavlink.endpoint': no port (expected udp:HOST:PORT), got 'udp:127.0.0.1'"),
            std::string::npos)
      << r.output;
  const CommandResult serial = runMonoalt("run --headless --set mavlink.endpoint=serial:/dev/ttyUSB0:57600");
  EXPECT_EQ(serial.exit_code, 2) << serial.output;
  EXPECT_NE(serial.output.find("serial endpoints are not supported yet"), std::string::npos) << serial.output;
  // The autopilot's attitude comes back on the link: without one there is none.
  const CommandResult attitude = runMonoalt("run --headless --set down.attitude_compensation=mavlink");
  EXPECT_EQ(attitude.exit_code, 2) << attitude.output;
  EXPECT_NE(attitude.output.find("error: down.attitude_compensation: mavlink needs mavlink.endpoint (the link the "
                                 "autopilot's ATTITUDE comes back on)\n"),
            std::string::npos)
      << attitude.output;
  EXPECT_EQ(std::count(attitude.output.begin(), attitude.output.end(), '\n'), 1) << "one line, nothing opened";
}

}  // namespace
}  // namespace monoalt::test
