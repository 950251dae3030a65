// The daemon's GPS time line against the frames': the bundle's NMEA log, logs off the frames' time, GGA only.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "daemon_test_support.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

using namespace std::chrono_literals;

TEST(Daemon, PlaysTheBundlesNmeaLogOnTheRecordedClockWithoutGpsd) {
  const std::string flight = flightBundle();
  const std::string dir = scratchDir("daemon_nmea_log");
  const std::string socket = dir + "/ctl.sock", rec = dir + "/rec", log = dir + "/run.log";
  // gps.host points where no gpsd listens: the fixes can only come from the log.
  ChildProcess daemon(
      {monoaltBinary(), "run", "--headless", "--from-bundle", flight, "--record", rec, "--socket", socket, "--set",
       "dac.kind=csv", "--set", "dac.csv_path=" + dir + "/dac.csv", "--set", "gps.source=nmea_log", "--set",
       "gps.host=127.0.0.1", "--set", "gps.port=" + std::to_string(freeLoopbackPort())},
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

TEST(Daemon, AnUnreadableNmeaLogIsAOneLineErrorAtStart) {
  const std::string dir = scratchDir("daemon_bad_nmea_log");
  const CommandResult r =
      runMonoalt("run --headless --socket '" + dir + "/ctl.sock' --set dac.kind=csv --set dac.csv_path='" + dir +
                 "/dac.csv' --set gps.source=nmea_log --set gps.nmea_log=/nonexistent/gps.nmea");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("/nonexistent/gps.nmea: cannot read NMEA log"), std::string::npos) << r.output;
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
  // One sentence per 0.1 s epoch now: gpsfake at 0.1 s a sentence keeps the log's own time. It
  // serves before the daemon starts, as in the other gpsfake tests.
  auto fake = startGpsfake(flight + "/gps.nmea", port, dir + "/gpsfake.log", "0.1");
  ASSERT_TRUE(fake);
  ChildProcess daemon(gpsfakeDaemon(flight, dir, port), log);
  const std::string playing = waitStatus(
      socket, 30.0, [](const std::string& s) { return s.find("end of the recorded video") != std::string::npos; });
  daemon.signal(SIGTERM);
  ASSERT_EQ(daemon.wait(20.0), 0) << readFile(log);
  const std::string text = readFile(log);
  // On failure, the daemon's log and what gpsfake said, and how many sentences reached the daemon
  // (its recording keeps them all): none is gpsd's silence, some without a fix is the daemon's.
  const std::string why = text + "gpsfake " + (fake->running() ? "still running" : "exited") + ", its log:\n" +
                          readFile(dir + "/gpsfake.log") + "sentences recorded by the daemon: " +
                          std::to_string(splitLines(readFile(rec + "/gps.nmea")).size()) + "\n";
  std::size_t warnings = 0;
  for (const std::string& line : splitLines(text)) {
    if (line.find("reports without a date (GGA without RMC or ZDA)") != std::string::npos) ++warnings;
  }
  EXPECT_EQ(warnings, 1U) << why;
  EXPECT_NE(text.find("playback: started by the GPS's first fix"), std::string::npos) << why;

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
  ASSERT_FALSE(errors.empty()) << why;
  std::sort(errors.begin(), errors.end());
  std::printf("[ daemon   ] GGA only over gpsd: %zu pairs, %zu valid, median error %.3f %%\n", pairs, valid,
              100.0 * errors[errors.size() / 2]);
  // Quiet, 170 of 173 pairs are valid; with the machine loaded (load 8 on 2 cores) the video
  // decodes slower than real time and the pairs that come after the log's end lose their speed.
  EXPECT_GT(pairs, 100U) << playing << why;
  EXPECT_GE(valid, pairs / 2) << why;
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

}  // namespace
}  // namespace monoalt::test
