// The live daemon end to end: a real gpsd started by gpsfake on a loopback port serving a simulated
// flight's NMEA, `monoalt run --headless` on file-backed capture of the same flight with the CSV
// D/A, AUTO over the control socket, the failsafe when gpsfake stops, SIGTERM, and `monoalt replay`
// of what was recorded. Plus the daemon's behaviour on a machine without any device.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <memory>
#include <regex>
#include <sstream>
#include <thread>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <fcntl.h>
#include <poll.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include "monoalt/control/laws.hpp"
#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

constexpr double kAltitudeTimeout_s = 0.5;  // failsafe.altitude_timeout_s default
constexpr double kTick_s = 0.05;            // control loop period (20 ms) with scheduling margin
constexpr double kSpeedMaxAge_s = 1.0;      // gps.max_age_s default: how long live holds a fix's speed
constexpr double kFilterStart_s = 1.0;      // fixes (10) after which two fused filters have settled
constexpr double kSpeedStartPart = 0.005;   // how far two settled fused filters can part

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

  // gpsd first, fed in real time (10 Hz epochs of 3 sentences). The daemon starts 2.5 s later:
  // its playback clock starts at the first fix it receives, 1.5 s into the video (the log starts
  // 1 s before the first frame), so each frame pair finds the fixes up to it.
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

  // gpsd goes away: an alarm, no speed, so no altitude; AUTO ends, both outputs neutral.
  fake.signal(SIGTERM);
  EXPECT_GE(fake.wait(10.0), 0) << "gpsfake did not stop";
  std::this_thread::sleep_for(2s);
  const std::string after_loss = ctl(socket, "status").output;
  EXPECT_NE(after_loss.find("mode: MANUAL"), std::string::npos) << after_loss;
  EXPECT_NE(after_loss.find("pitch_v: 2.500"), std::string::npos) << after_loss;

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
    if (r.utc_s <= t_loss + kTick_s) continue;
    EXPECT_EQ(r.mode, "MANUAL") << "at utc " << std::fixed << r.utc_s << ", gps lost at " << t_loss;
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
  const std::size_t frames_dropped = std::stoul(m[2].str());
  EXPECT_EQ(recorded["utc"].size(), frames_seen) << "frames lost from the recording";
  // The recording holds the frames from the first fix's time on, each as it was in the bundle.
  ASSERT_FALSE(recorded["utc"].empty());
  const double t_first_fix = logUtc(text, "", "playback: started by the GPS's first fix");
  const auto skipped = static_cast<std::size_t>(
      std::lower_bound(original["utc"].begin(), original["utc"].end(), recorded["utc"].front()) -
      original["utc"].begin());
  ASSERT_GT(skipped, 0U) << "the first frames, before the GPS's time, played";
  EXPECT_LT(original["utc"][skipped - 1], t_first_fix);
  EXPECT_LE(recorded["utc"].front() - t_first_fix, 0.034) << "the first frame after the first fix was passed over";
  ASSERT_LE(skipped + recorded["utc"].size(), original["utc"].size());
  for (std::size_t i = 0; i < recorded["utc"].size(); ++i) {
    ASSERT_EQ(recorded["utc"][i], original["utc"][skipped + i]) << i;
  }
  EXPECT_FALSE(readFile(rec + "/gps.nmea").empty());

  auto control = readCsvColumns(dir + "/replay/control.csv");
  const std::vector<double>& rep_utc = control["utc"];
  ASSERT_EQ(rep_utc.size(), frames_seen);
  // A frame the pipeline skipped (queue full on a busy machine) changes the pairs after it.
  double compare_until = t_loss;
  if (std::regex_search(text, m, std::regex(R"(oldest queued frame dropped \(at frame [0-9]+, utc ([0-9.]+)\))"))) {
    compare_until = std::min(compare_until, std::stod(m[1].str()) - 2 * 0.0334);
  }

  // What the daemon computed (live/altitude.csv of the recording) against replay of the recording.
  // The vision is the same code on the same pixels: equal. The speed is not quite: live has the
  // fixes received so far (it holds the newest one's speed where replay interpolates to the next),
  // and its first fix is gpsd's report of an epoch whose first sentence came before the daemon
  // connected, where replay reads that epoch from the recorded sentences; the fused filter then
  // starts apart and converges. So the altitude follows eq. 3 with live's own speed.
  auto live = readCsvColumns(rec + "/live/altitude.csv");
  auto replayed = readCsvColumns(dir + "/replay/altitude.csv");
  ASSERT_EQ(replayed["frame"].size(), rep_utc.size());  // no forward camera: one row per frame
  EXPECT_EQ(live["frame"].size(), frames_seen - frames_dropped) << "frames the daemon processed but did not record";
  auto same = [](double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); };
  std::map<int, std::size_t> live_row;  // frame -> row of live/altitude.csv
  std::size_t vision_compared = 0, speed_compared = 0;
  double max_speed_diff = 0.0, max_speed_diff_settled = 0.0;
  double first_live_speed_utc = NAN;
  for (std::size_t i = 0; i < live["frame"].size(); ++i) {
    const int f = static_cast<int>(live["frame"][i]);
    ASSERT_GE(f, 0);
    ASSERT_LT(static_cast<std::size_t>(f), replayed["frame"].size());
    live_row[f] = i;
    const auto j = static_cast<std::size_t>(f);
    ASSERT_EQ(live["utc"][i], replayed["utc"][j]) << "frame " << f;
    if (live["utc"][i] >= compare_until) continue;
    for (const char* c : {"direction_deg", "feature_blocks", "trusted_blocks", "direction_blocks"}) {
      EXPECT_TRUE(same(live[c][i], replayed[c][j])) << c << " of frame " << f << ": live " << live[c][i] << ", replay "
                                                    << replayed[c][j];
    }
    const double v_live = live["speed_mps"][i], v_rep = replayed["speed_mps"][j];
    if (std::isnan(v_live)) {
      EXPECT_EQ(live["valid"][i], 0.0) << "frame " << f << " valid without a speed";
    } else {
      // Live has a speed only from fixes replay has too.
      ASSERT_TRUE(std::isfinite(v_rep)) << "frame " << f;
      EXPECT_TRUE(same(live["disparity_px"][i], replayed["disparity_px"][j])) << "frame " << f;
      EXPECT_EQ(live["valid"][i], replayed["valid"][j]) << "frame " << f;
      // eq. 3 with live's speed: H = f b / d and b = v dt, so H_live v_rep = H_replay v_live, to
      // the print resolution (1 mm in H, 1e-4 m/s in v).
      const double h_live = live["altitude_raw_m"][i], h_rep = replayed["altitude_raw_m"][j];
      if (std::isfinite(h_rep)) {
        const double print = 0.0005 * (1.0 + v_live / v_rep) + h_rep * 0.00005 * (1.0 / v_rep + 1.0 / v_live);
        EXPECT_NEAR(h_live, h_rep * v_live / v_rep, print) << "frame " << f << ": speed live " << v_live << ", replay " << v_rep;
      }
      max_speed_diff = std::max(max_speed_diff, std::abs(v_live / v_rep - 1.0));
      // Live's speed is one replay had within the hold time (the newest fix's, up to
      // gps.max_age_s old), once the filters are past their start: both run the same filter on
      // the same fixes but for the first, whose receiver speed live may lack (its first speed is
      // then the second fix's alone, replay's a blend of both: half their difference, a few cm/s).
      // After kFilterStart_s of fixes they part by 0.13 % at most in the runs measured, then
      // converge: within kSpeedStartPart, below the GPS's own error (SPEC section 5: 1 % speed =
      // 1 % altitude).
      if (std::isnan(first_live_speed_utc)) first_live_speed_utc = live["utc"][i];
      if (live["utc"][i] < first_live_speed_utc + kFilterStart_s) {
        ++speed_compared;
        ++vision_compared;
        continue;
      }
      max_speed_diff_settled = std::max(max_speed_diff_settled, std::abs(v_live / v_rep - 1.0));
      double lo = v_rep, hi = v_rep;
      for (std::size_t b = j; b-- > 0 && replayed["utc"][j] - replayed["utc"][b] <= kSpeedMaxAge_s + 0.034;) {
        if (!std::isfinite(replayed["speed_mps"][b])) break;
        lo = std::min(lo, replayed["speed_mps"][b]);
        hi = std::max(hi, replayed["speed_mps"][b]);
      }
      EXPECT_GE(v_live, lo * (1.0 - kSpeedStartPart)) << "frame " << f << ": replay " << v_rep;
      EXPECT_LE(v_live, hi * (1.0 + kSpeedStartPart)) << "frame " << f << ": replay " << v_rep;
      ++speed_compared;
    }
    ++vision_compared;
  }
  EXPECT_GE(speed_compared, 60U) << "too few frames with a live speed (gpsfake behind? see the log)";

  // The D/A in AUTO is Table 1 of the height the daemon had: that of the newest frame processed
  // (the last one at or before the row, or the one before it if that one was still in the
  // pipeline), or of the newest valid frame before it while that is fresh, else neutral.
  const control::PitchLawParams law;  // target 30 m, the daemon's default
  const std::vector<double>& live_utc = live["utc"];
  auto expected = [&](std::size_t last_frame, double row_utc, double& height) {
    for (auto it = live_row.upper_bound(static_cast<int>(last_frame)); it != live_row.begin();) {
      --it;
      const std::size_t i = it->second;
      if (live["valid"][i] != 1.0) continue;
      if (row_utc - live_utc[i] > kAltitudeTimeout_s) break;
      height = live["height_m"][i];
      return control::pitchVoltage(height, law);
    }
    height = NAN;
    return control::kNeutral_v;
  };
  std::size_t compared = 0, newest = 0;
  for (const DacRow& r : rows) {
    if (r.mode != "AUTO" || r.utc_s < t_auto_row || r.utc_s >= compare_until) continue;
    const auto k = static_cast<std::size_t>(std::upper_bound(rep_utc.begin(), rep_utc.end(), r.utc_s) - rep_utc.begin());
    ASSERT_GE(k, 2U);
    bool ok = false;
    std::ostringstream seen;
    for (std::size_t j : {k - 1, k - 2}) {
      double h = NAN;
      const double v = expected(j, r.utc_s, h);
      // A height printed to 1 mm can sit on either side of a Table 1 step.
      if (std::abs(v - r.pitch_v) < 5e-4 || nearTable1Step(law.target_altitude_m - h, 0.001)) {
        ok = true;
        if (j == k - 1) ++newest;
      }
      seen << " frame " << j << ": " << std::setprecision(6) << h << " m -> " << v << " V;";
    }
    EXPECT_TRUE(ok) << "live pitch " << r.pitch_v << " V at utc " << std::fixed << r.utc_s << ";" << seen.str();
    EXPECT_EQ(r.roll_v, 2.5);  // no forward camera in this bundle: roll neutral (failsafe)
    ++compared;
  }
  EXPECT_GE(compared, 60U) << "too little AUTO time compared (drops? see the log)";
  std::printf("[ daemon   ] %zu AUTO samples, %zu of them Table 1 of the newest frame's height; %zu frames compared"
              " with replay, %zu with a speed, which parts by at most %.4f %% (%.4f %% after the filter's first %.1f s);"
              " gps lost at %.3f, %zu neutral samples after\n",
              compared, newest, vision_compared, speed_compared, 100.0 * max_speed_diff, 100.0 * max_speed_diff_settled,
              kFilterStart_s, t_loss, after);
  if (std::regex_search(text, m, std::regex(R"(down: [0-9]+ frames, [0-9]+ dropped, latency[^\n]*)"))) {
    std::printf("[ daemon   ] %s\n", m[0].str().c_str());
  }
}

/// With the fixes from the bundle's NMEA log: waits for a fresh fix, then asks for AUTO. The log's
/// fixes are on the frames' time line from the first frame on: AUTO is granted as soon as a pair
/// has an altitude (a loaded machine may need a few more frames for that). A missing fix is a
/// test failure and an empty result.
CommandResult autoOnceTheLogHasAFix(const std::string& socket, const std::string& log) {
  const std::string ready = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  EXPECT_NE(ready.find("gps: fix"), std::string::npos) << ready << readFile(log);
  if (ready.find("gps: fix") == std::string::npos) return {};
  CommandResult go = ctl(socket, "auto");
  for (int i = 0; i < 10 && go.output.find("REFUSED: no valid altitude") == 0; ++i) {
    std::this_thread::sleep_for(200ms);
    go = ctl(socket, "auto");
  }
  return go;
}

/// gpsfake serving `nmea` in real time (10 Hz epochs of 3 sentences) on 127.0.0.1:`port`, once
/// it accepts connections (nullptr and a test failure if it never does).
std::unique_ptr<ChildProcess> startGpsfake(const std::string& nmea, int port, const std::string& log) {
  auto fake = std::make_unique<ChildProcess>(
      std::vector<std::string>{"gpsfake", "-1", "-q", "-c", "0.0333", "-P", std::to_string(port), nmea}, log);
  for (int i = 0; i < 100 && !tcpAccepts(port); ++i) std::this_thread::sleep_for(100ms);
  EXPECT_TRUE(tcpAccepts(port)) << readFile(log);
  if (!tcpAccepts(port)) return nullptr;
  return fake;
}

std::vector<std::string> gpsfakeDaemon(const std::string& flight, const std::string& dir, int port) {
  return {monoaltBinary(),
          "run",
          "--headless",
          "--from-bundle",
          flight,
          "--record",
          dir + "/rec",
          "--socket",
          dir + "/ctl.sock",
          "--set",
          "dac.kind=csv",
          "--set",
          "dac.csv_path=" + dir + "/dac.csv",
          "--set",
          "gps.host=127.0.0.1",
          "--set",
          "gps.port=" + std::to_string(port)};
}

/// Every D/A sample within 0.004-4.996 V, and neutral MANUAL in each row from `from_utc_s` to
/// `until_utc_s`; the number of such rows.
std::size_t expectNeutralManualBetween(const std::vector<DacRow>& rows, double from_utc_s, double until_utc_s) {
  std::size_t n = 0;
  for (const DacRow& r : rows) {
    EXPECT_GE(r.pitch_v, 0.004);
    EXPECT_LE(r.pitch_v, 4.996);
    EXPECT_GE(r.roll_v, 0.004);
    EXPECT_LE(r.roll_v, 4.996);
    if (r.utc_s <= from_utc_s || r.utc_s >= until_utc_s) continue;
    EXPECT_EQ(r.mode, "MANUAL") << "at utc " << std::fixed << r.utc_s;
    EXPECT_EQ(r.pitch_v, 2.5) << "at utc " << std::fixed << r.utc_s;
    EXPECT_EQ(r.roll_v, 2.5) << "at utc " << std::fixed << r.utc_s;
    ++n;
  }
  return n;
}

// The field's order: the station is up before the GPS. --from-bundle's playback waits for the
// first fix, then plays the frames against the fix times: every pair has a current speed and AUTO
// is accepted. gpsfake killed mid-flight: the GPS alarm, AUTO ends, both outputs neutral, the
// frames play on.
TEST(Daemon, FromBundleStartedBeforeGpsfakeWaitsForItsFirstFixThenEveryPairHasASpeed) {
  if (!haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_before_gpsfake");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  const int port = freeLoopbackPort();
  ChildProcess daemon(gpsfakeDaemon(flight, dir, port), log);
  const std::string waiting = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("playback waits for the first fix") != std::string::npos;
  });
  ASSERT_NE(waiting.find("playback waits for the first fix"), std::string::npos) << waiting << readFile(log);
  std::this_thread::sleep_for(3s);
  const std::string before = ctl(socket, "status").output;
  EXPECT_NE(before.find("down: DOWN, 0.000 fps, 0 frames"), std::string::npos) << before;
  EXPECT_EQ(ctl(socket, "auto").output.rfind("REFUSED: no GPS fix", 0), 0U);

  auto fake = startGpsfake(flight + "/gps.nmea", port, dir + "/gpsfake.log");
  ASSERT_TRUE(fake);
  const CommandResult go = autoOnceTheLogHasAFix(socket, log);
  ASSERT_EQ(go.output, "OK AUTO\n") << readFile(log);
  std::this_thread::sleep_for(3s);
  const std::string in_auto = ctl(socket, "status").output;
  EXPECT_NE(in_auto.find("mode: AUTO"), std::string::npos) << in_auto;
  EXPECT_LT(statusNumber(in_auto, R"(age ([-0-9.]+) s)"), 0.3) << in_auto;

  fake->signal(SIGKILL);  // gpsfake and its gpsd
  EXPECT_GE(fake->wait(10.0), 0);
  std::this_thread::sleep_for(2s);
  const std::string after_loss = ctl(socket, "status").output;
  EXPECT_NE(after_loss.find("mode: MANUAL"), std::string::npos) << after_loss;
  EXPECT_NE(after_loss.find("pitch_v: 2.500"), std::string::npos) << after_loss;
  EXPECT_NE(after_loss.find("down: up"), std::string::npos) << after_loss;
  EXPECT_NE(after_loss.find("  gps: gpsd 127.0.0.1:" + std::to_string(port)), std::string::npos) << after_loss;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);

  // The recording begins with the first frame at the first fix's time (the GPS's log begins a
  // second before the frames: a fix before the first frame holds the clock there until the GPS
  // reaches it), and goes on frame by frame.
  auto recorded = readCsvColumns(rec + "/down.csv");
  auto original = readCsvColumns(flight + "/down.csv");
  ASSERT_GT(recorded["utc"].size(), 90U);
  const double t_first_fix = logUtc(text, "", "playback: started by the GPS's first fix");
  ASSERT_TRUE(std::isfinite(t_first_fix)) << text;
  const auto first = static_cast<std::size_t>(
      std::lower_bound(original["utc"].begin(), original["utc"].end(), t_first_fix) - original["utc"].begin());
  ASSERT_LE(first + recorded["utc"].size(), original["utc"].size());
  for (std::size_t i = 0; i < recorded["utc"].size(); ++i) {
    ASSERT_EQ(recorded["utc"][i], original["utc"][first + i]) << i;
  }
  // Every pair before the loss had a speed from the fixes (none "gps: stale").
  const double t_loss = logUtc(text, "mode AUTO", "ALARM gps:");
  ASSERT_TRUE(std::isfinite(t_loss)) << text;
  auto live = readCsvColumns(rec + "/live/altitude.csv");
  std::size_t pairs = 0, with_speed = 0, valid = 0;
  for (std::size_t i = 0; i < live["utc"].size(); ++i) {
    if (live["frame"][i] < 1 || live["utc"][i] >= t_loss) continue;
    ++pairs;
    if (std::isfinite(live["speed_mps"][i])) ++with_speed;
    if (live["valid"][i] == 1.0) ++valid;
  }
  std::printf("[ daemon   ] started 3 s before gpsfake: %zu pairs before the GPS loss, %zu with a speed, %zu valid\n",
              pairs, with_speed, valid);
  EXPECT_GT(pairs, 90U);
  EXPECT_GE(with_speed, pairs * 95 / 100) << text;
  EXPECT_GE(valid, pairs * 95 / 100) << text;
  const std::vector<DacRow> rows = readDac(dir + "/dac.csv");
  EXPECT_GT(expectNeutralManualBetween(rows, t_loss + kTick_s, INFINITY), 20U);
}

/// `nmea` from its first epoch (GGA) at or after `utc_s` (time of day from the GGA).
std::string nmeaFrom(const std::string& nmea, double utc_s) {
  const double day_s = std::fmod(utc_s, 86400.0);
  std::string out;
  bool on = false;
  for (const std::string& line : splitLines(nmea)) {
    if (!on && line.rfind("$GPGGA,", 0) == 0) {
      const double hhmmss = std::stod(line.substr(7, line.find(',', 7) - 7));
      const double t =
          std::floor(hhmmss / 1e4) * 3600 + std::fmod(std::floor(hhmmss / 1e2), 1e2) * 60 + std::fmod(hhmmss, 1e2);
      on = t >= day_s - 1e-3;
    }
    if (on) out += line + "\r\n";
  }
  return out;
}

// gpsd killed in AUTO (gpsfake and its gpsd, SIGKILL) and started again a few seconds later: the
// GPS alarm, AUTO ends with both outputs neutral; when the fixes come back the alarm clears and
// the pairs are valid again, but the mode stays MANUAL until the operator asks for AUTO.
TEST(Daemon, GpsdKilledAndRestartedInAutoAlarmsRecoversAndWaitsForTheOperator) {
  if (!haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_gpsd_restart");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  const int port = freeLoopbackPort();
  auto fake = startGpsfake(flight + "/gps.nmea", port, dir + "/gpsfake.log");
  ASSERT_TRUE(fake);
  ChildProcess daemon(gpsfakeDaemon(flight, dir, port), log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  std::this_thread::sleep_for(1500ms);
  fake->signal(SIGKILL);
  EXPECT_GE(fake->wait(10.0), 0);
  fake.reset();
  const std::string lost = waitStatus(socket, 3.0, [](const std::string& s) {
    // MANUAL is visible at once, the neutral pitch from the next control tick: wait for both.
    return s.find("mode: MANUAL") != std::string::npos && s.find("  gps: gpsd") != std::string::npos &&
           s.find("pitch_v: 2.500") != std::string::npos;
  });
  ASSERT_NE(lost.find("mode: MANUAL"), std::string::npos) << lost << readFile(log);
  EXPECT_NE(lost.find("pitch_v: 2.500"), std::string::npos) << lost;
  std::this_thread::sleep_for(1s);
  // A gpsd that starts again reports the present: the log from 2 s after now on (gpsfake takes
  // about a second to start, the daemon reconnects within one).
  const double now_utc_s = statusNumber(ctl(socket, "status").output, R"(utc: ([0-9.]+))");
  ASSERT_TRUE(std::isfinite(now_utc_s));
  const std::string tail = writeFile(dir + "/tail.nmea", nmeaFrom(readFile(flight + "/gps.nmea"), now_utc_s + 2.0));
  ASSERT_GT(readFile(tail).size(), 1000U);
  fake = startGpsfake(tail, port, dir + "/gpsfake2.log");
  ASSERT_TRUE(fake);
  const std::string back = waitStatus(socket, 8.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && s.find("  gps: ") == std::string::npos &&
           statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  ASSERT_NE(back.find("gps: fix"), std::string::npos) << back << readFile(log);
  EXPECT_EQ(back.find("  gps: "), std::string::npos) << back;         // the alarm cleared
  EXPECT_LT(statusNumber(back, R"(age ([-0-9.]+) s)"), 0.3) << back;  // valid pairs again
  EXPECT_NE(back.find("mode: MANUAL"), std::string::npos) << back;    // not resumed
  EXPECT_NE(back.find("pitch_v: 2.500"), std::string::npos) << back;
  const double t_back = statusNumber(back, R"(utc: ([0-9.]+))");
  std::this_thread::sleep_for(500ms);
  EXPECT_EQ(ctl(socket, "status").output.find("mode: AUTO"), std::string::npos);
  EXPECT_EQ(ctl(socket, "auto").output, "OK AUTO\n") << readFile(log);  // the operator
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  const double t_loss = logUtc(text, "mode AUTO", "ALARM gps:");
  EXPECT_NE(text.find("mode MANUAL (GPS lost): AUTO needs the operator again"), std::string::npos) << text;
  EXPECT_NE(text.find("alarm cleared gps"), std::string::npos) << text;
  const std::vector<DacRow> rows = readDac(dir + "/dac.csv");
  EXPECT_GT(expectNeutralManualBetween(rows, t_loss + kTick_s, t_back + 0.5), 50U);
  EXPECT_EQ(rows.back().mode, "MANUAL");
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
  // The daemon's socket: mode 0660, and ten clients that connect and say nothing delay no one
  // (test_control_socket times it to the millisecond; here the whole ctl process, start to exit).
  struct stat st {};
  ASSERT_EQ(stat(socket.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0660U);
  std::vector<int> idle;
  for (int i = 0; i < 10; ++i) {
    idle.push_back(::socket(AF_UNIX, SOCK_STREAM, 0));
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::snprintf(a.sun_path, sizeof a.sun_path, "%s", socket.c_str());
    EXPECT_EQ(connect(idle.back(), reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  }
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  for (const int fd : idle) close(fd);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM dac: /dev/comedi99: no such comedi device"), std::string::npos) << text;
  EXPECT_NE(text.find("AUTO refused (monoalt ctl): no D/A outputs"), std::string::npos) << text;
}

/// An "X server" on 127.0.0.1:6000+N that takes each connection and hangs up at once, as a server
/// that refuses the client does: DISPLAY=127.0.0.1:N then connects but no window can open.
class HangUpXServer {
public:
  HangUpXServer() {
    for (int n = 50; n < 400 && display_ < 0; ++n) {
      fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(static_cast<std::uint16_t>(6000 + n));
      a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
      if (bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && listen(fd_, 8) == 0) {
        display_ = n;
      } else {
        close(fd_);
      }
    }
    if (display_ < 0) return;
    thread_ = std::jthread([this](std::stop_token stop) {
      while (!stop.stop_requested()) {
        pollfd p{fd_, POLLIN, 0};
        if (poll(&p, 1, 50) > 0) close(accept(fd_, nullptr, nullptr));
      }
    });
  }
  ~HangUpXServer() {
    thread_ = {};
    if (display_ >= 0) close(fd_);
  }
  HangUpXServer(const HangUpXServer&) = delete;
  HangUpXServer& operator=(const HangUpXServer&) = delete;
  [[nodiscard]] int display() const { return display_; }

private:
  int fd_ = -1, display_ = -1;
  std::jthread thread_;
};

// Without --headless on a machine whose display cannot show the view (none named, none where it
// points, or one that refuses the client), the daemon warns once, before the D/A opens, and runs
// headless on its file-backed capture; Qt never gets to abort it (exit 134).
TEST(Daemon, WithoutAUsableDisplayItRunsHeadlessWithOneWarning) {
  const std::string flight = flightBundle();
  int absent = 99;
  while (std::filesystem::exists("/tmp/.X11-unix/X" + std::to_string(absent))) ++absent;
  HangUpXServer refusing;
  ASSERT_GE(refusing.display(), 0) << "no free port for the fake X server";
  struct Case {
    std::string name;
    std::vector<std::string> env;  ///< `env` arguments before the daemon's command line
    std::string reason;            ///< in the warning
  };
  const std::vector<Case> cases = {
      {"unset", {"-u", "DISPLAY", "-u", "WAYLAND_DISPLAY"}, "DISPLAY and WAYLAND_DISPLAY are not set"},
      {"nowhere", {"-u", "WAYLAND_DISPLAY", "DISPLAY=:" + std::to_string(absent)}, "no X server"},
      {"refused", {"-u", "WAYLAND_DISPLAY", "DISPLAY=127.0.0.1:" + std::to_string(refusing.display())},
       "cannot open a window"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const std::string dir = scratchDir("daemon_no_display_" + c.name);
    const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", dac = dir + "/dac.csv";
    std::vector<std::string> argv{"env", "-u", "QT_QPA_PLATFORM"};
    argv.insert(argv.end(), c.env.begin(), c.env.end());
    for (const std::string& a :
         {monoaltBinary(), std::string("run"), std::string("--from-bundle"), flight, std::string("--socket"), socket,
          std::string("--set"), std::string("dac.kind=csv"), std::string("--set"), "dac.csv_path=" + dac,
          std::string("--set"), std::string("gps.source=nmea_log")}) {
      argv.push_back(a);
    }
    ChildProcess daemon(argv, log);
    const std::string status =
        waitStatus(socket, 15.0, [](const std::string& s) { return s.find("down: up") != std::string::npos; });
    EXPECT_NE(status.find("down: up"), std::string::npos) << status << readFile(log);
    EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
    daemon.signal(SIGTERM);
    const int code = daemon.wait(15.0);
    EXPECT_EQ(code, 0) << "134 is SIGABRT (Qt)\n" << readFile(log);
    const std::string text = readFile(log);
    std::size_t warnings = 0;
    for (const std::string& line : splitLines(text)) {
      if (line.find("monoalt: warning: no operator view") == std::string::npos) continue;
      ++warnings;
      EXPECT_NE(line.find(c.reason), std::string::npos) << line;
      EXPECT_NE(line.find("running headless"), std::string::npos) << line;
    }
    EXPECT_EQ(warnings, 1U) << text;
    // Decided before the D/A opened (its first write follows the control socket's creation).
    EXPECT_LT(text.find("no operator view"), text.find("control socket")) << text;
    EXPECT_NE(text.find("down: "), std::string::npos) << text;
    const auto rows = readDac(dac);
    EXPECT_GT(rows.size(), 10U);
  }
}

// The check does not send a machine that can show the view headless: Qt's offscreen platform
// (no display needed) opens it, with no warning.
TEST(Daemon, WhereAWindowCanOpenTheViewOpens) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_offscreen_view");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({"env", "-u", "DISPLAY", "-u", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM=offscreen", monoaltBinary(),
                       "run", "--from-bundle", flight, "--socket", socket, "--set", "dac.kind=csv", "--set",
                       "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
                      log);
  const std::string status =
      waitStatus(socket, 15.0, [](const std::string& s) { return s.find("down: up") != std::string::npos; });
  EXPECT_NE(status.find("down: up"), std::string::npos) << status << readFile(log);
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(15.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_EQ(text.find("no operator view"), std::string::npos) << text;
  EXPECT_NE(text.find("or key 'a' in the view"), std::string::npos) << text;
}

TEST(Daemon, RefusesAutoWithoutGpsFix) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_no_gps");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log";
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.host=127.0.0.1", "--set",
                       "gps.port=" + std::to_string(freeLoopbackPort())},
                      log);
  // No GPS: the playback waits for its first fix, and says so.
  const std::string status =
      waitStatus(socket, 10.0, [](const std::string& s) { return s.find("gps: lost") != std::string::npos; });
  EXPECT_NE(status.find("gps: lost"), std::string::npos) << status;
  EXPECT_NE(status.find("down: DOWN, 0.000 fps, 0 frames"), std::string::npos) << status;
  EXPECT_NE(status.find("  down camera: playback waits for the first fix from gpsd://127.0.0.1:"), std::string::npos)
      << status;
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

TEST(Daemon, PlaysTheBundlesNmeaLogOnTheRecordedClockWithoutGpsd) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_nmea_log");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  // gps.host points where no gpsd listens: the fixes can only come from the log.
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket,
                       "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log",
                       "--set", "gps.host=127.0.0.1", "--set", "gps.port=" + std::to_string(freeLoopbackPort())},
                      log);
  const CommandResult go = autoOnceTheLogHasAFix(socket, log);
  EXPECT_EQ(go.output, "OK AUTO\n") << readFile(log);
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_EQ(text.find("cannot connect"), std::string::npos) << text;
  // The recording's gps.nmea is the log's sentences from its start, in order, as far as it played.
  const std::vector<std::string> recorded = splitLines(readFile(rec + "/gps.nmea"));
  const std::vector<std::string> original = splitLines(readFile(flight + "/gps.nmea"));
  ASSERT_GT(recorded.size(), 30U);  // the second before the first frame alone is 10 epochs of 3
  ASSERT_LE(recorded.size(), original.size());
  for (std::size_t i = 0; i < recorded.size(); ++i) ASSERT_EQ(recorded[i], original[i]) << "line " << i + 1;
}

// A crash while the D/A is open (a fault in any thread, an abort) leaves both outputs neutral:
// the fatal-signal handler writes 2.5 V on the already-open D/A, then the process dies of the
// signal as it would without it. In AUTO 10 m under the target the pitch output is not neutral,
// so the neutral last row is the handler's.
TEST(Daemon, AFatalSignalInAutoDrivesBothOutputsNeutralThenDiesOfIt) {
  const std::string flight = flightBundle();
  const rlimit no_core{0, 0};  // the daemons started below inherit it: no core files from them
  ASSERT_EQ(setrlimit(RLIMIT_CORE, &no_core), 0);
  for (const int sig : {SIGABRT, SIGSEGV}) {
    SCOPED_TRACE(strsignal(sig));
    const std::string dir = scratchDir("daemon_fatal_signal_" + std::to_string(sig));
    const std::string socket = dir + "/ctl.sock", dac = dir + "/dac.csv", log = dir + "/run.log";
    ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                         "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log", "--set",
                         "control.target_altitude_m=40"},
                        log);
    const CommandResult go = autoOnceTheLogHasAFix(socket, log);
    ASSERT_EQ(go.output, "OK AUTO\n") << readFile(log);
    const std::string in_auto = waitStatus(socket, 5.0, [](const std::string& s) {
      return s.find("mode: AUTO") != std::string::npos && s.find("pitch_v: 2.500") == std::string::npos;
    });
    ASSERT_EQ(in_auto.find("pitch_v: 2.500"), std::string::npos) << in_auto;
    daemon.signal(sig);
    EXPECT_EQ(daemon.wait(10.0), 128 + sig) << readFile(log);
    const std::vector<DacRow> rows = readDac(dac);
    ASSERT_GE(rows.size(), 2U);
    const DacRow& before = rows[rows.size() - 2];
    EXPECT_EQ(before.mode, "AUTO");
    EXPECT_NE(before.pitch_v, 2.5);
    const DacRow& last = rows.back();
    EXPECT_EQ(last.mode, "MANUAL");
    EXPECT_EQ(last.pitch_v, 2.5);
    EXPECT_EQ(last.roll_v, 2.5);
    EXPECT_EQ(last.utc_s, before.utc_s);  // at the time of the last sample written
    // Not the SIGTERM path: that one logs its stop.
    EXPECT_EQ(readFile(log).find("stopped: outputs neutral"), std::string::npos);
  }
}

// A file source that stalls (its downward frames pause for 3 s from 6 s in, as a decoder or disk
// that hangs would) raises the downward camera's alarm after capture.stall_alarm_s, shows it DOWN,
// and, with no frames, the pitch goes neutral as for a lost camera; the next frame clears it.
// Recorded with --record DIR/{utc}, as docs/monoalt.service does: a directory named by the start.
TEST(Daemon, AStalledFileSourceRaisesItsCameraAlarmAndTheFailsafeUntilFramesReturn) {
  const std::string dir = scratchDir("daemon_stalled_source");
  const std::string stalled = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log";
  std::filesystem::copy(flightBundle(), stalled, std::filesystem::copy_options::recursive);
  constexpr int kStallFrame = 180;
  constexpr double kStall_s = 3.0;
  std::string csv;
  for (const std::string& line : splitLines(readFile(stalled + "/down.csv"))) {
    int frame = 0;
    double utc_s = 0;
    if (std::sscanf(line.c_str(), "%d,%lf", &frame, &utc_s) != 2) {
      csv += line + "\n";
      continue;
    }
    char row[64];
    std::snprintf(row, sizeof row, "%d,%.6f\n", frame, frame >= kStallFrame ? utc_s + kStall_s : utc_s);
    csv += row;
  }
  writeFile(stalled + "/down.csv", csv);
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", stalled, "--record", dir + "/flights/{utc}",
                       "--socket", socket, "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set",
                       "gps.source=nmea_log"},
                      log);
  const std::string ready = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("gps: fix") != std::string::npos && statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  ASSERT_NE(ready.find("gps: fix"), std::string::npos) << ready << readFile(log);
  EXPECT_TRUE(std::regex_search(ready, std::regex("recording: " + dir + R"(/flights/20[0-9]{6}T[0-9]{6}Z\n)")))
      << ready;
  CommandResult go = ctl(socket, "auto");
  for (int i = 0; i < 10 && go.output.find("REFUSED: no valid altitude") == 0; ++i) {
    std::this_thread::sleep_for(200ms);
    go = ctl(socket, "auto");
  }
  ASSERT_EQ(go.output, "OK AUTO\n") << readFile(log);
  const std::string alarm = "no frame for more than 1.000 s (capture.stall_alarm_s)";
  const std::string during = waitStatus(socket, 12.0, [&](const std::string& s) { return s.find(alarm) != std::string::npos; });
  ASSERT_NE(during.find(alarm), std::string::npos) << during << readFile(log);
  EXPECT_NE(during.find("  down camera: file:" + stalled + "/down.mkv (real time): " + alarm), std::string::npos)
      << during;
  EXPECT_NE(during.find("down: DOWN"), std::string::npos) << during;
  EXPECT_NE(during.find("mode: AUTO"), std::string::npos) << during;
  EXPECT_NE(during.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << during;
  const std::string after = waitStatus(socket, 5.0, [&](const std::string& s) {
    return s.find("down: up") != std::string::npos && s.find(alarm) == std::string::npos;
  });
  EXPECT_NE(after.find("down: up"), std::string::npos) << after << readFile(log);
  EXPECT_EQ(after.find(alarm), std::string::npos) << after;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM down camera: file:" + stalled + "/down.mkv (real time): " + alarm), std::string::npos)
      << text;
  EXPECT_NE(text.find("alarm cleared down camera"), std::string::npos) << text;
  EXPECT_EQ(text.find("ALARM forward camera"), std::string::npos) << text;  // the forward video played on
}

/// Starts `argv` with RLIMIT_FSIZE at `limit` bytes and SIGXFSZ at its default (as from a shell
/// with `ulimit -f`: monoalt ignores it itself, so that a write past the limit fails with EFBIG,
/// as one on a full disk fails with ENOSPC); the test process keeps its own.
std::unique_ptr<ChildProcess> startWithFileSizeLimit(const std::vector<std::string>& argv, const std::string& log,
                                                     rlim_t limit) {
  rlimit saved{};
  EXPECT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  const rlimit limited{limit, saved.rlim_max};
  auto* const saved_xfsz = std::signal(SIGXFSZ, SIG_DFL);
  EXPECT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
  auto child = std::make_unique<ChildProcess>(argv, log);
  setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, saved_xfsz);
  return child;
}

/// `monoalt replay` of a recording made by a daemon that did not stop cleanly: it must exit 0 with
/// one altitude row per frame of the recording's down.csv (at least `min_frames`); the number of rows.
std::size_t expectReplaysWhole(const std::string& rec, const std::string& out, std::size_t min_frames) {
  const CommandResult rep = runMonoalt("replay --quiet --no-plot '" + rec + "' --out '" + out + "'");
  EXPECT_EQ(rep.exit_code, 0) << rep.output;
  // FFmpeg's word on the cut file ("File ended prematurely") in monoalt's format, as every line.
  for (const std::string& line : splitLines(rep.err)) EXPECT_EQ(line.rfind("monoalt: ", 0), 0U) << line;
  auto recorded = readCsvColumns(rec + "/down.csv");
  auto replayed = readCsvColumns(out + "/altitude.csv");
  EXPECT_GE(recorded["utc"].size(), min_frames);
  EXPECT_EQ(replayed["utc"].size(), recorded["utc"].size());
  EXPECT_EQ(replayed["utc"], recorded["utc"]);
  std::size_t valid = 0;
  for (const double v : replayed["valid"]) valid += v == 1.0 ? 1 : 0;
  EXPECT_GE(valid, recorded["utc"].size() * 9 / 10) << "the replayed pairs";
  return replayed["utc"].size();
}

// SIGKILL while recording (no chance to close anything): the bundle replays up to the kill, every
// frame its down.csv lists.
TEST(Daemon, SigkillDuringRecordLeavesABundleThatReplaysUpToTheKill) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_sigkill_record");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  std::this_thread::sleep_for(3s);
  daemon.signal(SIGKILL);
  EXPECT_EQ(daemon.wait(10.0), 128 + SIGKILL);
  const std::size_t frames = expectReplaysWhole(rec, dir + "/replay", 90);
  std::printf("[ daemon   ] SIGKILL after %zu recorded frames: replayed all of them\n", frames);
}

// The disk fills up during --record (each file limited to 20 MB with RLIMIT_FSIZE, as a full disk
// refuses the next write: EFBIG instead of ENOSPC, SIGXFSZ ignored): the recording stops with an
// alarm, the control goes on in AUTO, and what was recorded replays.
TEST(Daemon, ADiskFullDuringRecordStopsTheRecordingWithAnAlarmAndControlGoesOn) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_disk_full");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log", dac = dir + "/dac.csv";
  auto daemon_process = startWithFileSizeLimit(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log"},
      log, 20 << 20);
  ChildProcess& daemon = *daemon_process;
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  const std::string full =
      waitStatus(socket, 12.0, [](const std::string& s) { return s.find("  recording: ") != std::string::npos; });
  ASSERT_NE(full.find("  recording: "), std::string::npos) << full << readFile(log);
  EXPECT_NE(full.find("File too large"), std::string::npos) << full;
  EXPECT_NE(full.find("recording stopped"), std::string::npos) << full;
  std::this_thread::sleep_for(2s);
  const std::string later = ctl(socket, "status").output;
  EXPECT_NE(later.find("mode: AUTO"), std::string::npos) << later;  // control goes on
  EXPECT_LT(statusNumber(later, R"(age ([-0-9.]+) s)"), 0.3) << later;
  EXPECT_EQ(later.find("pitch_v: 2.500"), std::string::npos) << later;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM recording: "), std::string::npos) << text;
  // The D/A rows went on after the recording stopped (the D/A CSV is far below the limit).
  const std::vector<DacRow> rows = readDac(dac);
  const double t_full = logUtc(text, "", "ALARM recording:");
  ASSERT_TRUE(std::isfinite(t_full)) << text;
  std::size_t auto_after = 0;
  for (const DacRow& r : rows) auto_after += r.mode == "AUTO" && r.utc_s > t_full + 1.0 ? 1 : 0;
  EXPECT_GT(auto_after, 50U);
  const std::size_t frames = expectReplaysWhole(rec, dir + "/replay", 30);
  std::printf("[ daemon   ] disk full after %zu recorded frames: replayed all of them\n", frames);
}

// D/A writes that fail in AUTO (the CSV D/A's file at its size limit, 16 kB, about 9 s of rows):
// the D/A alarm, MANUAL at once, the D/A reopened (the CSV starts again, empty); AUTO is not
// resumed by the reopen, and MANUAL is answered all along.
TEST(Daemon, DacWritesThatFailInAutoForceManualAndTheDacIsReopened) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_dac_write_fails");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", dac = dir + "/dac.csv";
  auto daemon =
      startWithFileSizeLimit({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket,
                              "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.source=nmea_log"},
                             log, 16 << 10);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  // The reopen follows on the next control tick (the CSV opens again): the status keeps the count
  // and the error. Between the failed write and that tick the status says FAILED, and a slow
  // machine (TSan) can ask just then: wait for the reopen itself.
  const std::string failed = waitStatus(socket, 12.0, [](const std::string& s) {
    return s.find(" failed writes, the last: ") != std::string::npos && s.find("dac: ok") != std::string::npos;
  });
  ASSERT_NE(failed.find(" failed writes, the last: " + dac + ": D/A CSV write failed: File too large"),
            std::string::npos)
      << failed << readFile(log);
  EXPECT_NE(failed.find("dac: ok"), std::string::npos) << failed;       // reopened
  EXPECT_NE(failed.find("mode: MANUAL"), std::string::npos) << failed;  // and not resumed
  EXPECT_NE(failed.find("pitch_v: 2.500"), std::string::npos) << failed;
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  std::this_thread::sleep_for(500ms);
  EXPECT_NE(ctl(socket, "status").output.find("mode: MANUAL"), std::string::npos);
  daemon->signal(SIGTERM);
  ASSERT_EQ(daemon->wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("ALARM dac: " + dac + ": "), std::string::npos) << text;
  EXPECT_NE(text.find("mode MANUAL (D/A failure)"), std::string::npos) << text;
  EXPECT_LT(text.find("mode AUTO"), text.find("ALARM dac: ")) << text;
  EXPECT_NE(text.find("alarm cleared dac"), std::string::npos) << text;
  // The reopened D/A's rows: MANUAL, neutral, within range; the last the exit's neutral.
  const std::vector<DacRow> rows = readDac(dac);
  ASSERT_FALSE(rows.empty());
  EXPECT_GT(expectNeutralManualBetween(rows, -INFINITY, INFINITY), 10U);
}

// A file source that fails and vanishes mid-flight, then comes back: its video cut short under the
// reader (truncated in place: "video ends at frame N"), then gone ("cannot read video file"), then
// put back. The camera's alarm and DOWN while it is out, the pitch neutral (AUTO stays: a camera
// comes back by itself); once back, the alarm clears and the source plays from the present, with
// no burst of the frames it missed (no queue drops).
TEST(Daemon, AFileSourceThatErrorsAndVanishesComesBackAtThePresent) {
  const std::string dir = scratchDir("daemon_source_vanishes");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log", rec = dir + "/rec";
  std::filesystem::copy(flightBundle(), flight, std::filesystem::copy_options::recursive);
  const std::string video = flight + "/down.mkv", keep = dir + "/down.mkv.orig";
  std::filesystem::copy_file(video, keep);
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  // Cut to its first half under the open reader (about 6 s of the 12), then gone.
  std::filesystem::resize_file(video, std::filesystem::file_size(keep) / 2);
  const std::string errored =
      waitStatus(socket, 10.0, [](const std::string& s) { return s.find("video ends at frame") != std::string::npos; });
  ASSERT_NE(errored.find("  down camera: " + video + ": video ends at frame"), std::string::npos)
      << errored << readFile(log);
  EXPECT_NE(errored.find("down: DOWN"), std::string::npos) << errored;
  std::filesystem::remove(video);
  const std::string gone = waitStatus(
      socket, 3.0, [](const std::string& s) { return s.find("cannot read video file") != std::string::npos; });
  ASSERT_NE(gone.find("  down camera: " + video + ": cannot read video file; retrying every 1 s"), std::string::npos)
      << gone;
  EXPECT_NE(gone.find("mode: AUTO"), std::string::npos) << gone;
  EXPECT_NE(gone.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << gone;
  const double t_back = statusNumber(ctl(socket, "status").output, R"(utc: ([0-9.]+))");
  std::filesystem::copy_file(keep, video);
  const std::string back = waitStatus(socket, 4.0, [](const std::string& s) {
    return s.find("down: up") != std::string::npos && s.find("  down camera: ") == std::string::npos &&
           statusNumber(s, R"(age ([-0-9.]+) s)") < 0.3;
  });
  EXPECT_NE(back.find("down: up"), std::string::npos) << back << readFile(log);
  EXPECT_EQ(back.find("  down camera: "), std::string::npos) << back;
  EXPECT_LT(statusNumber(back, R"(age ([-0-9.]+) s)"), 0.3) << back;
  EXPECT_NE(back.find("mode: AUTO"), std::string::npos) << back;
  // The law again, not the failsafe (near the target the law itself gives 2.500 V).
  EXPECT_EQ(back.find("pitch_v: 2.500 (failsafe)"), std::string::npos) << back;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  // No burst: the outage's frames (about 30) played at once into the 4-frame queue drop most. A
  // quiet machine drops none; one loaded by other builds (load 5 on 2 cores) a frame or two.
  std::size_t drops = 0;
  for (const std::string& line : splitLines(text)) drops += line.find("oldest queued frame dropped") != std::string::npos;
  EXPECT_LE(drops, 3U) << text;
  EXPECT_EQ(text.find("is not after the last one"), std::string::npos) << text;
  // The recording: the frames before the cut, then a gap, then frames from the present on.
  auto recorded = readCsvColumns(rec + "/down.csv");
  const std::vector<double>& utc = recorded["utc"];
  std::size_t gap = 0;
  for (std::size_t i = 1; i < utc.size(); ++i) {
    if (utc[i] - utc[i - 1] > 0.5) gap = i;
  }
  ASSERT_GT(gap, 0U) << "no gap in the recording";
  EXPECT_GE(utc[gap], t_back) << "frames of the outage came after it";
  EXPECT_LT(utc[gap], t_back + 2.5);
  expectReplaysWhole(rec, dir + "/replay", 150);
}

TEST(Daemon, AnUnreadableNmeaLogIsAOneLineErrorAtStart) {
  const std::string dir = scratchDir("daemon_bad_nmea_log");
  const CommandResult r = runMonoalt("run --headless --socket '" + dir + "/ctl.sock' --set dac.kind=csv --set dac.csv_path='" +
                                     dir + "/dac.csv' --set gps.source=nmea_log --set gps.nmea_log=/nonexistent/gps.nmea");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("/nonexistent/gps.nmea: cannot read NMEA log"), std::string::npos) << r.output;
}

TEST(Daemon, BadConfigValueIsOneLineNamingTheKey) {
  const CommandResult r = runMonoalt("run --headless --set dac.kind=serial");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.output.find("key 'dac.kind'"), std::string::npos) << r.output;
}

TEST(Daemon, AnNmeaLogSourceWithoutALogIsAUsageErrorNamingTheKey) {
  const CommandResult r = runMonoalt("run --headless --set gps.source=nmea_log --set dac.kind=csv --set dac.csv_path=" +
                                     scratchDir("daemon_nmea_log_without_log") + "/dac.csv");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_EQ(r.output, "monoalt: error: gps.nmea_log: required with gps.source: nmea_log (or use --from-bundle)\n");
}

/// Every RMC of the log `path` a year earlier (its checksum recomputed): the log no longer meets
/// the frames.
void shiftRmcDatesAYearBack(const std::string& path) {
  std::string shifted;
  for (std::string line : splitLines(readFile(path))) {
    if (line.rfind("$GPRMC,", 0) == 0) {
      std::size_t at = 0;
      for (int comma = 0; comma < 9; ++comma) at = line.find(',', at) + 1;
      line[at + 5] = static_cast<char>(line[at + 5] == '0' ? '9' : line[at + 5] - 1);
      if (line[at + 5] == '9') line[at + 4] = static_cast<char>(line[at + 4] - 1);
      unsigned sum = 0;
      const std::size_t star = line.find('*');
      for (std::size_t i = 1; i < star; ++i) sum ^= static_cast<unsigned char>(line[i]);
      char hex[4];
      std::snprintf(hex, sizeof hex, "%02X", sum);
      line = line.substr(0, star + 1) + hex;
    }
    shifted += line + "\r\n";
  }
  writeFile(path, shifted);
}

TEST(Daemon, AnNmeaLogOffTheFramesTimeSaysSoAtStart) {
  const std::string dir = scratchDir("daemon_nmea_log_a_year_off");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") +
                       "' --out '" + flight + "' --duration 1")
                .exit_code,
            0);
  shiftRmcDatesAYearBack(flight + "/gps.nmea");
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log"},
                      log);
  const std::string status = waitStatus(socket, 10.0, [](const std::string& s) { return !s.empty(); });
  EXPECT_FALSE(status.empty()) << readFile(log);
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  std::size_t lines = 0;
  for (const std::string& line : splitLines(readFile(log))) {
    if (line.find("do not overlap in time") == std::string::npos) continue;
    ++lines;
    EXPECT_NE(line.find(flight + "/gps.nmea: the GPS fixes (2025-"), std::string::npos) << line;
    EXPECT_NE(line.find("and the frames (2026-"), std::string::npos) << line;
  }
  EXPECT_EQ(lines, 1U) << readFile(log);
}

// The same log a year off served live by gpsd to --from-bundle: the frames cannot follow a GPS
// that is not on their time line. One warning line with both spans, and the camera's alarm says
// why nothing plays (not "waits for the first fix" for ever).
TEST(Daemon, AGpsdLogOffTheBundlesTimeSaysSoWithBothSpans) {
  if (!haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string dir = scratchDir("daemon_gpsd_a_year_off");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") +
                       "' --out '" + flight + "' --duration 3")
                .exit_code,
            0);
  shiftRmcDatesAYearBack(flight + "/gps.nmea");
  const int port = freeLoopbackPort();
  auto fake = startGpsfake(flight + "/gps.nmea", port, dir + "/gpsfake.log");
  ASSERT_TRUE(fake);
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.host=127.0.0.1",
                       "--set", "gps.port=" + std::to_string(port)},
                      log);
  const std::string status = waitStatus(socket, 15.0, [](const std::string& s) {
    return s.find("waits for a GPS fix within the frames' time") != std::string::npos;
  });
  EXPECT_NE(status.find("down camera: playback waits for a GPS fix within the frames' time: the GPS fix (2025-"),
            std::string::npos)
      << status << readFile(log);
  EXPECT_NE(status.find("down: DOWN, 0.000 fps, 0 frames"), std::string::npos) << status;
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  std::size_t lines = 0;
  for (const std::string& line : splitLines(readFile(log))) {
    if (line.find("warning: playback:") == std::string::npos) continue;
    ++lines;
    EXPECT_NE(line.find("playback: the GPS fix (2025-"), std::string::npos) << line;
    EXPECT_NE(line.find("do not overlap in time (the fix is 365.0 days before the first frame)"), std::string::npos)
        << line;
    EXPECT_NE(line.find("and the frames (2026-"), std::string::npos) << line;
    EXPECT_NE(line.find("(gpsd://127.0.0.1:" + std::to_string(port) + ")"), std::string::npos) << line;
  }
  EXPECT_EQ(lines, 1U) << readFile(log);
}

// A receiver that sends GGA only, served by gpsd to --from-bundle: gpsd has no date, its reports
// carry no time. The daemon dates them by the session clock (the frames' day), with one warning:
// the playback starts, the pairs have a speed (from the positions), and the recording replays.
TEST(Daemon, AGgaOnlyReceiverOverGpsdIsDatedByTheFramesAndItsRecordingReplays) {
  if (!haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string dir = scratchDir("daemon_gpsd_gga_only");
  const std::string flight = dir + "/flight", socket = dir + "/ctl.sock", log = dir + "/run.log", rec = dir + "/rec";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_construction_roads_1.jpg") +
                       "' --out '" + flight + "' --duration 6")
                .exit_code,
            0);
  std::string gga_only;
  for (const std::string& line : splitLines(readFile(flight + "/gps.nmea"))) {
    if (line.find("GGA,") != std::string::npos) gga_only += line + "\r\n";
  }
  writeFile(flight + "/gps.nmea", gga_only);
  const int port = freeLoopbackPort();
  std::vector<std::string> args = gpsfakeDaemon(flight, dir, port);
  ChildProcess daemon(args, log);
  ASSERT_FALSE(waitStatus(socket, 10.0, [](const std::string& s) { return !s.empty(); }).empty()) << readFile(log);
  // One sentence per 0.1 s epoch now: gpsfake at 0.1 s a sentence keeps the log's own time.
  ChildProcess fake({"gpsfake", "-1", "-q", "-c", "0.1", "-P", std::to_string(port), flight + "/gps.nmea"},
                    dir + "/gpsfake.log");
  const std::string playing = waitStatus(socket, 30.0, [](const std::string& s) {
    return s.find("end of the recorded video") != std::string::npos;
  });
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  std::size_t warnings = 0;
  for (const std::string& line : splitLines(text)) {
    if (line.find("reports without a date (GGA without RMC or ZDA)") != std::string::npos) ++warnings;
  }
  EXPECT_EQ(warnings, 1U) << text;
  EXPECT_NE(text.find("playback: started by the GPS's first fix"), std::string::npos) << text;

  auto live = readCsvColumns(rec + "/live/altitude.csv");
  auto truth = readCsvColumns(flight + "/truth.csv");
  std::map<double, double> true_altitude;
  for (std::size_t i = 0; i < truth["utc"].size(); ++i) true_altitude[truth["utc"][i]] = truth["altitude_true_m"][i];
  // Up to the end of the log, or the GPS's silence where a loaded machine decodes the video
  // slower than gpsfake serves the log (live, no fix for gps.max_age_s is no altitude).
  double until_utc_s = logUtc(text, "playback: started", "ALARM gps:");
  if (!std::isfinite(until_utc_s)) until_utc_s = INFINITY;
  std::size_t pairs = 0, valid = 0;
  std::vector<double> errors;
  for (std::size_t i = 0; i < live["utc"].size(); ++i) {
    if (live["frame"][i] < 1 || live["utc"][i] >= until_utc_s) continue;
    ++pairs;
    if (live["valid"][i] != 1.0) continue;
    ++valid;
    const auto t = true_altitude.lower_bound(live["utc"][i] - 1e-4);
    ASSERT_NE(t, true_altitude.end());
    errors.push_back(std::abs(live["altitude_m"][i] / t->second - 1.0));
  }
  ASSERT_FALSE(errors.empty()) << text;
  std::sort(errors.begin(), errors.end());
  std::printf("[ daemon   ] GGA only over gpsd: %zu pairs, %zu valid, median error %.3f %%\n", pairs, valid,
              100.0 * errors[errors.size() / 2]);
  // Quiet, 170 of 173 pairs are valid; with the machine loaded (load 8 on 2 cores) the video
  // decodes slower than real time and the pairs that come after the log's end lose their speed.
  EXPECT_GT(pairs, 100U) << playing << text;
  EXPECT_GE(valid, pairs / 2) << text;
  // Speed from the GGA positions alone, no receiver speed: it carries the position noise.
  EXPECT_LT(errors[errors.size() / 2], 0.015);

  // Its recording replays: the log without a date is dated by the frames, as live; replay does
  // not depend on the machine's load.
  const CommandResult replay = runMonoalt("replay '" + rec + "' --out '" + dir + "/replay'");
  ASSERT_EQ(replay.exit_code, 0) << replay.output;
  auto replayed = readCsvColumns(dir + "/replay/altitude.csv");
  std::size_t replay_valid = 0;
  for (double v : replayed["valid"]) replay_valid += v == 1.0 ? 1 : 0;
  EXPECT_GE(replay_valid, (replayed["valid"].size() - 1) * 95 / 100) << replay.output;
}

/// The read end of a FIFO with a 4 KiB buffer, drained by a thread while `draining` is set: a D/A
/// "device" whose writes block as soon as the test stops reading.
class StallingReader {
public:
  explicit StallingReader(const std::string& path) {
    EXPECT_EQ(::mkfifo(path.c_str(), 0600), 0) << path;
    fd_ = ::open(path.c_str(), O_RDONLY | O_NONBLOCK);  // the writer's open then does not block
    EXPECT_GE(fd_, 0) << path;
    EXPECT_GT(::fcntl(fd_, F_SETPIPE_SZ, 4096), 0);
    thread_ = std::thread([this] {
      char buf[4096];
      while (!done_) {
        if (draining_) {
          const ssize_t n = ::read(fd_, buf, sizeof buf);
          if (n > 0) read_ += static_cast<std::size_t>(n);
        }
        std::this_thread::sleep_for(5ms);
      }
    });
  }
  ~StallingReader() {
    done_ = true;
    thread_.join();
    ::close(fd_);
  }
  StallingReader(const StallingReader&) = delete;
  StallingReader& operator=(const StallingReader&) = delete;
  void drain(bool on) { draining_ = on; }
  [[nodiscard]] std::size_t bytesRead() const { return read_; }

private:
  int fd_ = -1;
  std::atomic<bool> draining_{true}, done_{false};
  std::atomic<std::size_t> read_{0};
  std::thread thread_;
};

// A D/A write that never returns (a driver or a USB device that hangs; here a FIFO nobody reads):
// the alarm says the outputs are frozen and to take over on the transmitter, the mode goes MANUAL
// and `ctl manual` still answers at once. When the write returns, the alarm clears. A stop while
// a write hangs does not hang: the daemon exits (1) within seconds, saying why.
TEST(Daemon, ADacWriteThatHangsRaisesItsAlarmGoesManualAndNeverHangsTheStop) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_dac_write_hangs");
  const std::string socket = dir + "/ctl.sock", log = dir + "/run.log", fifo = dir + "/dac.fifo";
  StallingReader reader(fifo);
  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--socket", socket, "--set",
                       "dac.kind=csv", "--set", "dac.csv_path=" + fifo, "--set", "gps.source=nmea_log"},
                      log);
  ASSERT_EQ(autoOnceTheLogHasAFix(socket, log).output, "OK AUTO\n") << readFile(log);
  reader.drain(false);
  // The alarm is raised just before the mode goes MANUAL: wait for both.
  const std::string hung = waitStatus(socket, 15.0, [](const std::string& s) {
    return s.find("a write has not returned for") != std::string::npos && s.find("mode: MANUAL") != std::string::npos;
  });
  ASSERT_NE(hung.find("dac: csv:" + fifo + ": a write has not returned for"), std::string::npos) << hung << readFile(log);
  EXPECT_NE(hung.find("the outputs are frozen at their last voltages; take over on the transmitter"), std::string::npos)
      << hung;
  EXPECT_NE(hung.find("mode: MANUAL"), std::string::npos) << hung;
  // The whole ctl process, start to exit, as in the other tests (the socket's own answer is timed
  // to the millisecond in test_control_socket): the hung write holds no lock the answer needs.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(ctl(socket, "manual").output, "OK MANUAL\n");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  const std::string refused = ctl(socket, "auto").output;
  EXPECT_EQ(refused.rfind("REFUSED", 0), 0U) << refused;

  reader.drain(true);  // the driver returns
  const std::string back = waitStatus(socket, 10.0, [](const std::string& s) {
    return s.find("a write has not returned") == std::string::npos && s.find("pitch_v: 2.500") != std::string::npos;
  });
  EXPECT_EQ(back.find("a write has not returned"), std::string::npos) << back << readFile(log);
  EXPECT_NE(back.find("mode: MANUAL"), std::string::npos) << back;

  reader.drain(false);  // hangs again, and the operator stops the daemon
  waitStatus(socket, 15.0,
             [](const std::string& s) { return s.find("a write has not returned for") != std::string::npos; });
  const auto stop0 = std::chrono::steady_clock::now();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(10.0), 1) << readFile(log);
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - stop0).count(), 5.0);
  const std::string text = readFile(log);
  EXPECT_NE(text.find("mode MANUAL (D/A write hangs)"), std::string::npos) << text;
  EXPECT_NE(text.find("alarm cleared dac"), std::string::npos) << text;
  EXPECT_NE(text.find("exiting without the neutral write, the outputs stay frozen"), std::string::npos) << text;
}

}  // namespace
}  // namespace monoalt::test
