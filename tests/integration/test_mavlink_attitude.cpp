// down.attitude_compensation: mavlink end to end: `monoalt run --headless --from-bundle` on a
// simulated flight that rolls, pitches and yaws, with a UDP peer of this test in the autopilot's
// place sending ATTITUDE at 50 Hz with the simulator's own attitude (time_boot_ms on the peer's
// clock, which knows the daemon's only through `ctl status`). Against the same flight with
// compensation off: the autopilot's attitude must make the altitude clearly better, a peer that
// sends nothing must leave it as it is, and replay of the recording must remove the same rotation.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "monoalt/core/units.hpp"
#include "monoalt/mavlink/messages.hpp"
#include "monoalt/runtime/control_socket.hpp"
#include "monoalt/sim/attitude.hpp"
#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"
#include "support/udp_collector.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;
using Columns = std::map<std::string, std::vector<double>>;

constexpr double kStart_s = 1780000000.0;  // monoalt simulate's first frame
constexpr double kDuration_s = 5.0;
constexpr int kSeed = 11;
// The peer's time_boot_ms of the flight's first frame: it booted a minute before.
constexpr double kBootBefore_s = 60.0;

double secondsSince(Clock::time_point t0, Clock::time_point t) { return std::chrono::duration<double>(t - t0).count(); }

std::string ctlStatus(const std::string& socket) { return runMonoalt("ctl --socket '" + socket + "' status").output; }

/// The daemon's time line against the steady clock: utc = steady seconds + offset, from the
/// status (on the control socket itself: no process to start) with the shortest round trip of a few.
double daemonClockOffset(const std::string& socket, Clock::time_point t0) {
  double best_rtt = 1e9, offset = 0.0;
  for (int i = 0; i < 20; ++i) {
    const auto before = Clock::now();
    std::string s;
    try {
      s = runtime::controlRequest(socket, "status");
    } catch (const std::runtime_error&) {  // not listening yet
      std::this_thread::sleep_for(10ms);
      continue;
    }
    const auto after = Clock::now();
    const auto at = s.find("utc: ");
    if (at == std::string::npos) continue;
    const double utc = std::strtod(s.c_str() + at + 5, nullptr);
    const double rtt = secondsSince(before, after);
    if (rtt < best_rtt) {
      best_rtt = rtt;
      offset = utc - 0.5 * (secondsSince(t0, before) + secondsSince(t0, after));
    }
  }
  std::printf("[mavlink attitude] daemon clock from its status, round trip %.2f ms\n", 1e3 * best_rtt);
  EXPECT_LT(best_rtt, 0.01);
  return offset;
}

struct Live {
  Columns altitude;
  std::string status, rec;
};

/// One daemon run over the bundle with `mode`; with `attitude` the peer streams it as ATTITUDE.
Live runDaemon(const std::string& bundle, const std::string& dir, const std::string& mode,
               const sim::AttitudeProfile* attitude) {
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  UdpCollector peer;
  const auto t0 = Clock::now();
  ChildProcess daemon({monoaltBinary(),
                       "run",
                       "--headless",
                       "--from-bundle",
                       bundle,
                       "--record",
                       rec,
                       "--socket",
                       socket,
                       "--set",
                       "dac.kind=csv",
                       "--set",
                       "dac.csv_path=" + dir + "/dac.csv",
                       "--set",
                       "gps.source=nmea_log",
                       "--set",
                       "down.max_altitude_m=200",
                       "--set",
                       "down.attitude_compensation=" + mode,
                       "--set",
                       "mavlink.endpoint=udp:127.0.0.1:" + std::to_string(peer.port())},
                      log);
  while (!peer.hasSource() && Clock::now() - t0 < 10s) std::this_thread::sleep_for(5ms);
  EXPECT_TRUE(peer.hasSource()) << readFile(log);
  if (attitude) {
    // ATTITUDE at 50 Hz, each sent when the daemon's clock reaches its time, until the video ends.
    const double offset = daemonClockOffset(socket, t0);
    const auto utcNow = [&] { return secondsSince(t0, Clock::now()) + offset; };
    std::uint8_t sequence = 0;
    for (double t = std::ceil(utcNow() * 50.0) / 50.0; t < kStart_s + kDuration_s + 0.5; t += 0.02) {
      const double wait_s = t - utcNow();
      if (wait_s > 0) std::this_thread::sleep_for(std::chrono::duration<double>(wait_s));
      mavlink::Attitude a;
      a.time_boot_ms = static_cast<std::uint32_t>(std::lround(1e3 * (t - kStart_s + kBootBefore_s)));
      a.roll_rad = static_cast<float>(core::kDegToRad * attitude->rollAt(t));
      a.pitch_rad = static_cast<float>(core::kDegToRad * attitude->pitchAt(t));
      a.yaw_rad = static_cast<float>(core::kDegToRad * attitude->yawAt(t));
      EXPECT_TRUE(peer.reply(mavlink::encode(a, {1, 1, sequence++})));
    }
  }
  std::string status;
  while (Clock::now() - t0 < 40s) {
    status = ctlStatus(socket);
    if (status.find("end of the recorded video") != std::string::npos) break;
    std::this_thread::sleep_for(200ms);
  }
  EXPECT_NE(status.find("end of the recorded video"), std::string::npos) << status << readFile(log);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(20.0), 0) << readFile(log);
  peer.stop();
  return {readCsvColumns(rec + "/live/altitude.csv"), status, rec};
}

struct Figures {
  std::size_t pairs = 0;
  double median_pct = 0.0, p95_pct = 0.0;
};

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
}

/// The raw altitude's error against the simulator's truth, pairs matched by their frame's time.
Figures figures(const Columns& alt, const Columns& truth) {
  std::map<long long, double> true_m;
  for (std::size_t i = 0; i < truth.at("utc").size(); ++i) {
    true_m[std::llround(1e6 * truth.at("utc")[i])] = truth.at("altitude_true_m")[i];
  }
  std::vector<double> err;
  for (std::size_t i = 0; i < alt.at("utc").size(); ++i) {
    if (alt.at("valid")[i] != 1.0) continue;
    const auto it = true_m.find(std::llround(1e6 * alt.at("utc")[i]));
    if (it == true_m.end() || !std::isfinite(it->second)) continue;
    err.push_back(100.0 * std::abs(alt.at("altitude_raw_m")[i] / it->second - 1.0));
  }
  if (err.empty()) return {};
  return {err.size(), quantile(err, 0.5), quantile(err, 0.95)};
}

TEST(MavlinkAttitude, TheAutopilotsAttitudeCompensatesTheDownwardPairs) {
  const std::string dir = scratchDir("mavlink_attitude");
  const std::string bundle = dir + "/flight";
  char args[1024];
  std::snprintf(args, sizeof args,
                "simulate --quiet --texture '%s' --out '%s' --altitude 30 --speed 12 --duration %g --seed %d "
                "--codec h264 --roll-amplitude 5 --roll-period 3 --pitch-amplitude 2 --pitch-period 4 "
                "--yaw-amplitude 1.5 --yaw-period 5",
                dataPath("textures/aerial_construction_roads_1.jpg").c_str(), bundle.c_str(), kDuration_s, kSeed);
  ASSERT_EQ(runMonoalt(args).exit_code, 0);
  const sim::AttitudeProfile truth_attitude = sim::makeAttitudeProfile(kStart_s, 5.0, 3.0, 2.0, 4.0, kSeed, 1.5, 5.0);
  const Columns truth = readCsvColumns(bundle + "/truth.csv");
  ASSERT_EQ(truth.at("utc").front(), kStart_s);
  // The profile is the one the simulator flew: its attitude at frame 10's pair mid-time.
  const double mid10 = 0.5 * (truth.at("utc")[9] + truth.at("utc")[10]);
  ASSERT_NEAR(truth.at("roll_true_deg")[10], truth_attitude.rollAt(mid10), 0.05);

  const Live on = runDaemon(bundle, dir + "/mavlink", "mavlink", &truth_attitude);
  const Live silent = runDaemon(bundle, dir + "/silent", "mavlink", nullptr);
  const Live off = runDaemon(bundle, dir + "/off", "off", nullptr);
  const Figures f_on = figures(on.altitude, truth), f_silent = figures(silent.altitude, truth),
                f_off = figures(off.altitude, truth);
  for (const auto& [name, f] :
       {std::pair{"mavlink", f_on}, std::pair{"silent peer", f_silent}, std::pair{"off", f_off}}) {
    std::printf("[mavlink attitude] %-12s %3zu valid pairs, raw altitude error median %.3f %% p95 %.3f %%\n", name,
                f.pairs, f.median_pct, f.p95_pct);
  }
  std::size_t compensated = 0;
  for (double a : on.altitude.at("attitude")) compensated += a == 1.0 ? 1 : 0;
  std::printf("[mavlink attitude] %zu of %zu pairs compensated with the autopilot's attitude\n", compensated,
              on.altitude.at("attitude").size());

  // The autopilot's attitude: the rotation removed, the geometry tilted.
  ASSERT_GE(f_on.pairs, 120U);
  EXPECT_GE(compensated, on.altitude.at("attitude").size() * 8 / 10) << on.status;
  EXPECT_LT(f_on.median_pct, f_off.median_pct / 3.0);
  EXPECT_LT(f_on.p95_pct, f_off.p95_pct / 2.0);
  EXPECT_NE(on.status.find("; attitude compensation: "), std::string::npos) << on.status;
  EXPECT_EQ(on.status.find("autopilot attitude: no ATTITUDE received"), std::string::npos) << on.status;

  // A peer that sends nothing: as off (two live runs: the live GPS speed may differ by a fix).
  EXPECT_LE(f_silent.median_pct, 1.05 * f_off.median_pct + 0.05);
  EXPECT_LE(f_silent.p95_pct, 1.05 * f_off.p95_pct + 0.05);
  EXPECT_GE(f_silent.pairs, f_off.pairs - 2);
  EXPECT_NE(silent.status.find("autopilot attitude: no ATTITUDE received from the autopilot yet: pairs measured as "
                               "with down.attitude_compensation: off"),
            std::string::npos)
      << silent.status;

  // The recording keeps what the autopilot sent: replay removes the same rotation pair by pair
  // (its altitudes differ from live's only by the GPS speed: replay interpolates the whole log).
  ASSERT_TRUE(std::ifstream(on.rec + "/autopilot_attitude.csv").good());
  const CommandResult r = runMonoalt("replay --quiet --no-plot '" + on.rec + "' --out '" + dir +
                                     "/replay' --set down.attitude_compensation=mavlink");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const Columns replayed = readCsvColumns(dir + "/replay/altitude.csv");
  // Pair by pair, by frame number: a loaded machine (or TSan) can drop a frame or two in the live
  // pipeline, which the recording still holds. The rotation removed and what the vision made of
  // it (direction, disparity) are the daemon's; the altitude is too wherever those and the GPS
  // speed are the same.
  std::map<double, std::size_t> live_row;
  for (std::size_t j = 0; j < on.altitude.at("frame").size(); ++j) live_row[on.altitude.at("frame")[j]] = j;
  ASSERT_GE(live_row.size(), replayed.at("frame").size() * 95 / 100);
  std::size_t rows = 0, same = 0, same_speed = 0, same_altitude = 0;
  for (std::size_t i = 0; i < replayed.at("frame").size(); ++i) {
    const double frame = replayed.at("frame")[i];
    const auto found = live_row.find(frame);
    // Dropped live, or its pair's first frame was (live then paired it with an older one).
    if (found == live_row.end() || (frame > 0 && live_row.count(frame - 1) == 0)) continue;
    const std::size_t j = found->second;
    if (on.altitude.at("valid")[j] != 1.0 && replayed.at("valid")[i] != 1.0) continue;
    ++rows;
    bool equal = true;
    for (const char* c : {"valid", "attitude", "roll_rate_deg_s", "pitch_rate_deg_s", "yaw_rate_deg_s", "direction_deg",
                          "disparity_px"}) {
      const double a = replayed.at(c)[i], b = on.altitude.at(c)[j];
      equal = equal && (a == b || (std::isnan(a) && std::isnan(b)));
    }
    same += equal ? 1 : 0;
    // Where the vision differs (a pair the loaded daemon made from other samples), so may the altitude.
    if (equal && replayed.at("speed_mps")[i] == on.altitude.at("speed_mps")[j]) {
      ++same_speed;
      same_altitude += replayed.at("altitude_raw_m")[i] == on.altitude.at("altitude_raw_m")[j] ? 1 : 0;
    }
  }
  std::printf(
      "[mavlink attitude] replay of the recording: %zu of %zu valid pairs with the daemon's rotation, "
      "direction and disparity; %zu of the %zu of those with its GPS speed with its altitude\n",
      same, rows, same_altitude, same_speed);
  EXPECT_GE(same, rows * 98 / 100);
  EXPECT_EQ(same_altitude, same_speed);
}

}  // namespace
}  // namespace monoalt::test
