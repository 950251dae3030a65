// The daemon against a real gpsd (gpsfake): AUTO matching replay, GPS loss and restart, playback led by it.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <map>
#include <regex>
#include <sstream>
#include <thread>

#include "daemon_test_support.hpp"
#include "monoalt/control/laws.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

constexpr double kAltitudeTimeout_s = 0.5;  // failsafe.altitude_timeout_s default
constexpr double kTick_s = 0.05;            // control loop period (20 ms) with scheduling margin
constexpr double kSpeedMaxAge_s = 1.0;      // gps.max_age_s default: how long live holds a fix's speed
constexpr double kFilterStart_s = 1.0;      // fixes (10) after which two fused filters have settled
constexpr double kSpeedStartPart = 0.005;   // how far two settled fused filters can part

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

  ChildProcess daemon({monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket",
                       socket, "--set", "dac.kind=csv", "--set", "dac.csv_path=" + dac, "--set", "gps.host=127.0.0.1",
                       "--set", "gps.port=" + std::to_string(port)},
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

  const double t_auto = logUtc(text, "", "mode AUTO");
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
      EXPECT_TRUE(same(live[c][i], replayed[c][j]))
          << c << " of frame " << f << ": live " << live[c][i] << ", replay " << replayed[c][j];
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
        EXPECT_NEAR(h_live, h_rep * v_live / v_rep, print)
            << "frame " << f << ": speed live " << v_live << ", replay " << v_rep;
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
    const auto k =
        static_cast<std::size_t>(std::upper_bound(rep_utc.begin(), rep_utc.end(), r.utc_s) - rep_utc.begin());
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
  std::printf(
      "[ daemon   ] %zu AUTO samples, %zu of them Table 1 of the newest frame's height; %zu frames compared"
      " with replay, %zu with a speed, which parts by at most %.4f %% (%.4f %% after the filter's first %.1f s);"
      " gps lost at %.3f, %zu neutral samples after\n",
      compared, newest, vision_compared, speed_compared, 100.0 * max_speed_diff, 100.0 * max_speed_diff_settled,
      kFilterStart_s, t_loss, after);
  if (std::regex_search(text, m, std::regex(R"(down: [0-9]+ frames, [0-9]+ dropped, latency[^\n]*)"))) {
    std::printf("[ daemon   ] %s\n", m[0].str().c_str());
  }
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

}  // namespace
}  // namespace monoalt::test
