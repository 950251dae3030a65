// The gpsd client against a real gpsd started by gpsfake on a loopback port: the fixes it makes
// of gpsd's TPV reports equal those the NMEA reader makes of the same log, the raw NMEA comes
// through, and the end of gpsd is seen as a lost connection, then reconnection is attempted.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <cmath>
#include <functional>
#include <map>
#include <thread>

#include "monoalt/gps/nmea.hpp"
#include "monoalt/gpsd/gpsd_client.hpp"
#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::gpsd {
namespace {

struct Received {
  std::vector<core::GpsFix> epochs;
  std::vector<std::string> nmea;
  bool lost = false;
  std::string error;
  std::vector<std::string> warnings;
};

/// Serves `log` through gpsfake (one pass, `cycle_s` between sentences), collects everything up
/// to the log's last epoch (or 10 s of silence: a loaded machine can stall gpsfake for seconds),
/// then stops gpsfake and its gpsd and waits for the client to notice.
Received serveAndCollect(const std::string& log, double cycle_s, double last_epoch_utc_s, const std::string& scratch,
                         std::function<double()> reference_utc_s = {}) {
  Received r;
  const int port = test::freeLoopbackPort();
  test::ChildProcess fake({"gpsfake", "-1", "-q", "-c", std::to_string(cycle_s), "-P", std::to_string(port), log},
                          scratch + "/gpsfake.log");
  GpsdClient client({"127.0.0.1", port, 0.05, std::move(reference_utc_s)});
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  auto last_news = std::chrono::steady_clock::now();
  bool was_connected = false;
  bool stopped = false;
  while (std::chrono::steady_clock::now() < deadline) {
    GpsPoll p = client.poll(0.05);
    for (const auto& f : p.fixes) mergeFix(r.epochs, f);
    r.nmea.insert(r.nmea.end(), p.nmea.begin(), p.nmea.end());
    if (!p.warning.empty()) r.warnings.push_back(p.warning);
    if (!p.fixes.empty()) last_news = std::chrono::steady_clock::now();
    if (p.connected) was_connected = true;
    if (was_connected && !p.connected) {
      r.lost = true;
      r.error = p.error;
      break;
    }
    const bool at_end = !r.epochs.empty() && r.epochs.back().utc_s >= last_epoch_utc_s;
    if (!stopped && (at_end || std::chrono::steady_clock::now() - last_news > std::chrono::seconds(10))) {
      std::this_thread::sleep_for(std::chrono::milliseconds(200));  // the epoch's last sentences
      for (const auto& f : client.poll(0.05).fixes) mergeFix(r.epochs, f);
      fake.signal(SIGTERM);  // gpsfake and its gpsd: "gpsd stopped"
      stopped = true;
    }
  }
  return r;
}

class GpsdClientTest : public ::testing::TestWithParam<std::pair<const char*, double>> {};

TEST_P(GpsdClientTest, FixesEqualTheNmeaReadersForTheSameLog) {
  if (!test::haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const auto [name, cycle_s] = GetParam();
  const std::string log = test::dataPath(name);
  const std::string scratch = test::scratchDir(std::string("gpsd_") + std::to_string(std::hash<std::string>{}(name)));
  const gps::NmeaLog truth = gps::parseNmea(test::readFile(log));
  ASSERT_GT(truth.fixes.size(), 10U);
  const Received got = serveAndCollect(log, cycle_s, truth.fixes.back().utc_s, scratch);
  EXPECT_TRUE(got.lost) << "gpsd's end not seen";
  EXPECT_NE(got.error.find("127.0.0.1:"), std::string::npos) << got.error;

  std::map<double, const core::GpsFix*> by_time;
  for (const auto& f : truth.fixes) by_time[f.utc_s] = &f;
  // gpsd opens the device when the first client watches: the log's first epochs may pass before
  // that, and the first epoch seen may be partial. Every later one must be there, and equal.
  ASSERT_GE(got.epochs.size(), 3U);
  std::size_t compared = 0;
  for (std::size_t i = 1; i < got.epochs.size(); ++i) {
    const core::GpsFix& g = got.epochs[i];
    auto it = by_time.find(g.utc_s);
    ASSERT_NE(it, by_time.end()) << "epoch " << std::fixed << g.utc_s << " not in the NMEA reader's fixes";
    const core::GpsFix& t = *it->second;
    SCOPED_TRACE(::testing::Message() << "epoch " << std::fixed << g.utc_s);
    EXPECT_EQ(g.has_position, t.has_position);
    // gpsd's JSON prints degrees with 9 decimals (0.1 mm), metres and m/s with 3, track with 4.
    if (t.has_position) {
      EXPECT_NEAR(g.lat_deg, t.lat_deg, 1e-8);
      EXPECT_NEAR(g.lon_deg, t.lon_deg, 1e-8);
    }
    if (std::isfinite(t.alt_msl_m)) {
      EXPECT_NEAR(g.alt_msl_m, t.alt_msl_m, 1e-3);
    }
    EXPECT_EQ(std::isfinite(g.speed_mps), std::isfinite(t.speed_mps));
    if (std::isfinite(t.speed_mps)) {
      // The log holds knots (RMC) and km/h (VTG) to 3 decimals, gpsd uses one and prints m/s to 3.
      EXPECT_NEAR(g.speed_mps, t.speed_mps, 1e-3);
    }
    if (std::isfinite(t.course_deg) && std::isfinite(g.course_deg)) {
      EXPECT_NEAR(g.course_deg, t.course_deg, 1e-4);
    }
    ++compared;
  }
  const auto last = by_time.find(got.epochs.back().utc_s);
  const auto seen_to_end = std::distance(last, by_time.end());
  EXPECT_EQ(seen_to_end, 1) << "the log's last epochs never came through";
  EXPECT_GE(compared, truth.fixes.size() / 2) << "most of the log was lost before the client connected";

  // The raw NMEA is what the log holds (checked sentence by sentence), for the recording.
  ASSERT_FALSE(got.nmea.empty());
  const std::string text = test::readFile(log);
  for (const auto& s : got.nmea) {
    EXPECT_EQ(gps::checkSentence(s), "") << s;
    EXPECT_NE(text.find(s), std::string::npos) << "not in the log: " << s;
  }
}

INSTANTIATE_TEST_SUITE_P(Logs, GpsdClientTest,
                         ::testing::Values(std::pair{"sample_flight/gps.nmea", 0.0333},
                                           std::pair{"nmea/nmea_static_ublox_neo_m9n.log", 0.005}));

// A receiver that sends GGA only: gpsd has no date, so its TPVs carry no time. The client dates
// each by its GGA's time of day on the day nearest the session clock (the frames' time in a
// replay), exactly as the NMEA reader dates such a log, and says so once.
TEST(GpsdClient, ReportsWithoutADateAreDatedByTheSessionClockWithOneWarning) {
  if (!test::haveProgram("gpsfake")) GTEST_SKIP() << "gpsfake not installed (Debian package gpsd-clients)";
  const std::string scratch = test::scratchDir("gpsd_gga_only");
  std::string gga_only;
  for (const std::string& line : test::splitLines(test::readFile(test::dataPath("sample_flight/gps.nmea")))) {
    if (line.find("GGA,") != std::string::npos) gga_only += line + "\r\n";
  }
  const std::string log = scratch + "/gga_only.nmea";
  test::writeFile(log, gga_only);
  // The session's clock a few hours into the flight's day: the GGA times of day land on that day.
  const gps::NmeaLog dated = gps::parseNmea(test::readFile(test::dataPath("sample_flight/gps.nmea")));
  ASSERT_GT(dated.fixes.size(), 10U);
  const double session_utc_s = dated.fixes.front().utc_s + 3.0 * 3600.0;
  gps::NmeaParams params;
  params.frames_utc_s = session_utc_s;
  const gps::NmeaLog truth = gps::parseNmea(gga_only, params);
  ASSERT_EQ(truth.dated_by, gps::DateSource::frames);
  ASSERT_EQ(truth.fixes.front().utc_s, dated.fixes.front().utc_s);
  const Received got =
      serveAndCollect(log, 0.0333, truth.fixes.back().utc_s, scratch, [session_utc_s] { return session_utc_s; });
  ASSERT_GE(got.epochs.size(), 3U) << "no fix from a GGA-only log";
  std::map<double, const core::GpsFix*> by_time;
  for (const auto& f : truth.fixes) by_time[f.utc_s] = &f;
  for (const core::GpsFix& g : got.epochs) {
    auto it = by_time.find(g.utc_s);
    ASSERT_NE(it, by_time.end()) << "epoch " << std::fixed << g.utc_s << " not dated as the NMEA reader dates it";
    EXPECT_TRUE(g.has_position);
    EXPECT_NEAR(g.lat_deg, it->second->lat_deg, 1e-8);
    EXPECT_NEAR(g.lon_deg, it->second->lon_deg, 1e-8);
  }
  ASSERT_EQ(got.warnings.size(), 1U);
  EXPECT_NE(got.warnings[0].find("127.0.0.1:"), std::string::npos) << got.warnings[0];
  EXPECT_NE(got.warnings[0].find("reports without a date (GGA without RMC or ZDA)"), std::string::npos)
      << got.warnings[0];
}

TEST(GpsdClient, NoGpsdGivesAnErrorNamingHostAndPortAndNeverThrows) {
  const int port = test::freeLoopbackPort();
  GpsdClient client({"127.0.0.1", port, 0.05, {}});
  const GpsPoll p = client.poll(0.1);
  EXPECT_FALSE(p.connected);
  EXPECT_NE(p.error.find("127.0.0.1:" + std::to_string(port)), std::string::npos) << p.error;
  EXPECT_EQ(p.error.find('\n'), std::string::npos);
}

TEST(GpsdClient, MergeReplacesAnEpochsEarlierReport) {
  std::vector<core::GpsFix> h;
  core::GpsFix a;
  a.utc_s = 10.0;
  a.speed_mps = 1.0;
  mergeFix(h, a);
  a.alt_msl_m = 400.0;
  mergeFix(h, a);
  core::GpsFix b = a;
  b.utc_s = 10.1;
  mergeFix(h, b);
  ASSERT_EQ(h.size(), 2U);
  EXPECT_EQ(h[0].alt_msl_m, 400.0);
  EXPECT_EQ(h[1].utc_s, 10.1);
}

}  // namespace
}  // namespace monoalt::gpsd
