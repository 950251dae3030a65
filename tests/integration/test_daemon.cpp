// The live daemon end to end: a real gpsd started by gpsfake on a loopback port serving a simulated
// flight's NMEA, `monoalt run --headless` on file-backed capture of the same flight with the CSV
// D/A, AUTO over the control socket, the failsafe when gpsfake stops, SIGTERM, and `monoalt replay`
// of what was recorded. Plus the daemon's behaviour on a machine without any device.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

constexpr double kAltitudeTimeout_s = 0.5;  // failsafe.altitude_timeout_s default
constexpr double kTick_s = 0.05;            // control loop period (20 ms) with scheduling margin

/// The simulated flight, made once per test process: 12 s at 30 m over a textured town, H.264
/// (cheap to decode). Each test has its own copy: ctest runs each test in its own process, and
/// a shared one could be rewritten under a running daemon.
const std::string& flightBundle() {
  static const std::string dir = [] {
    const std::string d =
        scratchDir(std::string("daemon_flight_") + ::testing::UnitTest::GetInstance()->current_test_info()->name()) +
        "/flight";
    const CommandResult r = runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") +
                                       "' --out '" + d + "' --altitude 30 --speed 12 --duration 12 --seed 11 --codec h264");
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return d;
  }();
  return dir;
}

bool tcpAccepts(int port) {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
  close(s);
  return ok;
}

CommandResult ctl(const std::string& socket, const std::string& request) {
  return runMonoalt("ctl --socket '" + socket + "' " + request);
}

/// Polls `ctl status` until `pred(status text)` holds or the timeout passes; returns the last text.
template <typename Pred>
std::string waitStatus(const std::string& socket, double timeout_s, Pred pred) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::string last;
  while (std::chrono::steady_clock::now() < deadline) {
    const CommandResult r = ctl(socket, "status");
    last = r.output;
    if (r.exit_code == 0 && pred(last)) return last;
    std::this_thread::sleep_for(100ms);
  }
  return last;
}

double statusNumber(const std::string& text, const std::string& pattern) {
  std::smatch m;
  if (std::regex_search(text, m, std::regex(pattern))) return std::stod(m[1].str());
  return NAN;
}

struct DacRow {
  double utc_s;
  std::string mode;
  double pitch_v, roll_v;
};

std::vector<DacRow> readDac(const std::string& path) {
  std::vector<DacRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "utc,mode,pitch_v,roll_v");
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    DacRow r{};
    std::string utc, pitch, roll;
    std::getline(ss, utc, ',');
    std::getline(ss, r.mode, ',');
    std::getline(ss, pitch, ',');
    std::getline(ss, roll, ',');
    r.utc_s = std::stod(utc);
    r.pitch_v = std::stod(pitch);
    r.roll_v = std::stod(roll);
    rows.push_back(r);
  }
  return rows;
}

/// The session utc of the first log line matching `pattern` after the line matching `after`.
double logUtc(const std::string& log, const std::string& after, const std::string& pattern) {
  std::size_t from = after.empty() ? 0 : log.find(after);
  if (from == std::string::npos) return NAN;
  std::smatch m;
  const std::string rest = log.substr(from);
  if (std::regex_search(rest, m, std::regex(pattern + R"([^\n]*\(utc ([0-9.]+)\))"))) return std::stod(m[1].str());
  return NAN;
}

/// dH within `eps` of a Table 1 step (every 2 m band edge, saturation at +-10 m).
bool nearTable1Step(double delta_h_m, double eps) {
  if (!std::isfinite(delta_h_m)) return false;
  const double nearest_edge = 2.0 * std::round(delta_h_m / 2.0);
  return std::abs(delta_h_m - nearest_edge) < eps;
}

TEST(Daemon, AutoOverGpsfakeMatchesReplayFailsafeOnGpsLossAndStopsCleanly) {
  if (!haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string flight = flightBundle();
  ASSERT_TRUE(std::filesystem::exists(flight + "/down.mkv"));
  const std::string dir = scratchDir("daemon_gpsfake");
  const std::string socket = dir + "/ctl.sock", dac = dir + "/dac.csv", rec = dir + "/rec", log = dir + "/run.log";
  const int port = freeLoopbackPort();

  // gpsd first, fed in real time (10 Hz epochs of 3 sentences). The daemon starts 2.5 s later,
  // so its GPS leads the video (the log also starts 1 s before the first frame): each frame pair
  // then finds the fixes around it, as replay does.
  ChildProcess fake({"gpsfake", "-1", "-q", "-c", "0.0333", "-P", std::to_string(port), flight + "/gps.nmea"},
                    dir + "/gpsfake.log");
  const auto fake_start = std::chrono::steady_clock::now();
  for (int i = 0; i < 100 && !tcpAccepts(port); ++i) std::this_thread::sleep_for(100ms);
  ASSERT_TRUE(tcpAccepts(port)) << readFile(dir + "/gpsfake.log");
  std::this_thread::sleep_until(fake_start + 2500ms);

  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket,
                       "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.host=127.0.0.1", "--set",
                       "gps.port=" + std::to_string(port)},
                      log);
  const std::string ready = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  ASSERT_NE(ready.find("mode: MANUAL"), std::string::npos) << ready << readFile(log);
  // On a loaded machine gpsfake can stall for over a second, or fall behind the video (the
  // daemon then rightly refuses: "no GPS fix", or "no valid altitude" while no fix precedes the
  // frames); ask again while the fixes catch up, for at most 5 s.
  CommandResult go = ctl(socket, "auto");
  for (int i = 0; i < 25 && go.exit_code == 1 &&
                  (go.output.find("REFUSED: no GPS fix") == 0 || go.output.find("REFUSED: no valid altitude") == 0);
       ++i) {
    std::this_thread::sleep_for(200ms);
    go = ctl(socket, "auto");
  }
  ASSERT_EQ(go.exit_code, 0) << go.output << readFile(log);
  EXPECT_EQ(go.output, "OK AUTO\n");
  std::this_thread::sleep_for(3s);
  const std::string in_auto = ctl(socket, "status").output;
  EXPECT_NE(in_auto.find("mode: AUTO"), std::string::npos) << in_auto;

  // gpsd goes away: an alarm, no speed, so no altitude, so pitch neutral within the failsafe time.
  fake.signal(SIGTERM);
  EXPECT_GE(fake.wait(10.0), 0) << "gpsfake did not stop";
  std::this_thread::sleep_for(2s);
  const std::string after_loss = ctl(socket, "status").output;
  EXPECT_NE(after_loss.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << after_loss;

  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);

  // --- the D/A record ---
  const std::vector<DacRow> rows = readDac(dac);
  ASSERT_GT(rows.size(), 100U);
  for (const DacRow& r : rows) {
    ASSERT_GE(r.pitch_v, 0.004);
    ASSERT_LE(r.pitch_v, 4.996);
    ASSERT_GE(r.roll_v, 0.004);
    ASSERT_LE(r.roll_v, 4.996);
  }
  EXPECT_EQ(rows.back().mode, "MANUAL");
  EXPECT_EQ(rows.back().pitch_v, 2.5);  // SIGTERM: both outputs neutral
  EXPECT_EQ(rows.back().roll_v, 2.5);

  const double t_auto = logUtc(text, "", "mode AUTO") ;
  const double t_loss = logUtc(text, "mode AUTO", "ALARM gps:");
  const auto first_auto = std::find_if(rows.begin(), rows.end(), [](const DacRow& r) { return r.mode == "AUTO"; });
  ASSERT_NE(first_auto, rows.end());
  const double t_auto_row = first_auto->utc_s;
  ASSERT_TRUE(std::isfinite(t_loss)) << "no GPS alarm after AUTO in the log:\n" << text;
  (void)t_auto;
  std::size_t after = 0;
  for (const DacRow& r : rows) {
    if (r.mode != "AUTO" || r.utc_s <= t_loss + kAltitudeTimeout_s + kTick_s) continue;
    EXPECT_EQ(r.pitch_v, 2.5) << "pitch not neutral at utc " << std::fixed << r.utc_s << ", gps lost at " << t_loss;
    ++after;
  }
  EXPECT_GT(after, 20U) << "too few samples after the GPS loss";

  // --- the recording replays, and replay computes what the daemon wrote ---
  const CommandResult rep = runMonoalt("replay --quiet --no-plot '" + rec + "' --out '" + dir + "/replay'");
  ASSERT_EQ(rep.exit_code, 0) << rep.output;
  auto recorded = readCsvColumns(rec + "/down.csv");
  auto original = readCsvColumns(flight + "/down.csv");
  std::smatch m;
  ASSERT_TRUE(std::regex_search(text, m, std::regex(R"(down: ([0-9]+) frames, ([0-9]+) dropped)"))) << text;
  const std::size_t frames_seen = std::stoul(m[1].str());
  EXPECT_EQ(recorded["utc"].size(), frames_seen) << "frames lost from the recording";
  ASSERT_LE(recorded["utc"].size(), original["utc"].size());
  for (std::size_t i = 0; i < recorded["utc"].size(); ++i) ASSERT_EQ(recorded["utc"][i], original["utc"][i]) << i;
  EXPECT_FALSE(readFile(rec + "/gps.nmea").empty());

  auto control = readCsvColumns(dir + "/replay/control.csv");
  const std::vector<double>& rep_utc = control["utc"];
  ASSERT_EQ(rep_utc.size(), frames_seen);
  // A frame the pipeline skipped (queue full on a busy machine) changes the pairs after it.
  double compare_until = t_loss;
  if (std::regex_search(text, m, std::regex(R"(oldest queued frame dropped \(at frame [0-9]+, utc ([0-9.]+)\))"))) {
    compare_until = std::min(compare_until, std::stod(m[1].str()) - 2 * 0.0334);
  }
  // Between two GPS fixes the daemon holds the last fix's speed; replay interpolates between the
  // fixes around the pair (it has them all). Their altitudes then differ by up to the altitude
  // times the relative change of speed over one GPS period (0.1 s: three frames earlier), plus
  // gpsd's 1 mm/s print resolution (2 cm): near a Table 1 step either voltage is the right one.
  auto altitude_csv = readCsvColumns(dir + "/replay/altitude.csv");
  ASSERT_EQ(altitude_csv["speed_mps"].size(), rep_utc.size());  // no forward camera: one row per frame
  auto stepTolerance = [&](std::size_t j) {
    const double v = altitude_csv["speed_mps"][j];
    const double v_before = j >= 3 ? altitude_csv["speed_mps"][j - 3] : v;
    const double h = altitude_csv["altitude_m"][j];
    const double held = std::isfinite(v) && std::isfinite(v_before) && std::isfinite(h) && v > 0.0
                            ? h * std::abs(v - v_before) / v
                            : 0.0;
    return 0.02 + held;
  };
  std::size_t compared = 0, exact = 0;
  for (const DacRow& r : rows) {
    if (r.mode != "AUTO" || r.utc_s < t_auto_row || r.utc_s >= compare_until) continue;
    // The row reflects the newest frame processed: the last frame at or before its time, or the
    // one before it if that one was still in the pipeline.
    const auto k = static_cast<std::size_t>(std::upper_bound(rep_utc.begin(), rep_utc.end(), r.utc_s) - rep_utc.begin());
    ASSERT_GE(k, 2U);
    bool ok = false;
    for (std::size_t j : {k - 1, k - 2}) {
      const double dh = control["delta_h_m"][j];
      if (std::abs(control["pitch_v"][j] - r.pitch_v) < 5e-4 || nearTable1Step(dh, stepTolerance(j))) ok = true;
    }
    if (std::abs(control["pitch_v"][k - 1] - r.pitch_v) < 5e-4) ++exact;
    EXPECT_TRUE(ok) << "live pitch " << r.pitch_v << " V at utc " << std::fixed << r.utc_s << ", replay "
                    << control["pitch_v"][k - 1] << " / " << control["pitch_v"][k - 2] << " V";
    EXPECT_EQ(r.roll_v, 2.5);  // no forward camera in this bundle: roll neutral (failsafe)
    ++compared;
  }
  EXPECT_GE(compared, 60U) << "too little AUTO time compared (drops? see the log)";
  std::printf("[ daemon   ] %zu AUTO samples compared with replay, %zu equal to the newest frame's; gps lost at %.3f,"
              " %zu neutral samples after\n",
              compared, exact, t_loss, after);
  if (std::regex_search(text, m, std::regex(R"(down: [0-9]+ frames, [0-9]+ dropped, latency[^\n]*)"))) {
    std::printf("[ daemon   ] %s\n", m[0].str().c_str());
  }
}

TEST(Daemon, WithoutDevicesItRunsRaisesAlarmsNamingThemAndRefusesAuto) {
  const std::string dir = scratchDir("daemon_no_devices");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--socket", socket, "--set", "capture.down.device=/dev/video99",
                       "--set", "capture.forward.device=/dev/video98", "--set", "dac.device=/dev/comedi99", "--set",
                       "gps.host=127.0.0.1", "--set", "gps.port=" + std::to_string(freeLoopbackPort())},
                      log);
  const std::string status = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("/dev/video99") != std::string::npos && s.find("/dev/video98") != std::string::npos;
  });
  EXPECT_NE(status.find("down: DOWN"), std::string::npos) << status;
  EXPECT_NE(status.find("dac: FAILED /dev/comedi99: no such comedi device"), std::string::npos) << status;
  EXPECT_NE(status.find("down camera: /dev/video99: no such capture device"), std::string::npos) << status;
  const CommandResult go = ctl(socket, "auto");
  EXPECT_EQ(go.exit_code, 1);
  EXPECT_EQ(go.output.rfind("REFUSED: no D/A outputs (/dev/comedi99: ", 0), 0U) << go.output;
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM dac: /dev/comedi99: no such comedi device"), std::string::npos) << text;
  EXPECT_NE(text.find("AUTO refused (monoalt ctl): no D/A outputs"), std::string::npos) << text;
}

TEST(Daemon, RefusesAutoWithoutGpsFix) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_no_gps");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.host=127.0.0.1", "--set",
                       "gps.port=" + std::to_string(freeLoopbackPort())},
                      log);
  const std::string status = waitStatus(socket, 10.0, [](const std::string& s) { return s.find("down: up") != std::string::npos; });
  EXPECT_NE(status.find("gps: lost"), std::string::npos) << status;
  const CommandResult go = ctl(socket, "auto");
  EXPECT_EQ(go.exit_code, 1);
  EXPECT_EQ(go.output.rfind("REFUSED: no GPS fix", 0), 0U) << go.output;
  daemon.signal(SIGINT);
  EXPECT_EQ(daemon.wait(10.0), 0) << readFile(log);
  const auto rows = readDac(dir + "/dac.csv");
  ASSERT_FALSE(rows.empty());
  for (const auto& r : rows) {
    EXPECT_EQ(r.mode, "MANUAL");
    EXPECT_EQ(r.pitch_v, 2.5);
  }
}

TEST(Daemon, BadConfigValueIsOneLineNamingTheKey) {
  const CommandResult r = runMonoalt("run --headless --set dac.kind=serial");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("key 'dac.kind'"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace monoalt::test
