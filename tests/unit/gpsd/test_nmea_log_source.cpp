// The NMEA-log GPS source on a fake clock: every epoch once, in time order, never before its time
// and no later than the poll that reaches it; its raw sentences with it; a bounded wait per poll;
// a log that cannot be used is one line naming it. And the factory that picks a source.
#include <gtest/gtest.h>

#include <initializer_list>
#include <string>
#include <vector>

#include "monoalt/gps/nmea.hpp"
#include "monoalt/gpsd/gps_source.hpp"
#include "monoalt/gpsd/nmea_log_source.hpp"
#include "support/child_process.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::gpsd {
namespace {

/// A clock that only moves when the source waits, recording each wait.
struct FakeClock {
  double t_s = 0.0;
  std::vector<double> waits_s;
  LogClock clock() {
    return {[this] { return t_s; },
            [this](double s) {
              waits_s.push_back(s);
              t_s += s;
            }};
  }
};

std::string lines(std::initializer_list<std::string> bodies) {
  std::string out;
  for (const std::string& b : bodies) out += (b.empty() || b[0] == '#' ? b : gps::withChecksum(b)) + "\r\n";
  return out;
}

// 2020-01-01, 10:00:00 + k/2 s: RMC, GGA, VTG per epoch, and a GSV and a comment between them.
const std::string kGga = ",4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
const std::string kLog = lines({
    "# a gpsd test-log header",
    "$GPRMC,100000.0,A,4807.038,N,01131.000,E,10.0,45.0,010120",
    "$GPGGA,100000.0" + kGga,
    "$GPVTG,45.0,T,,M,10.0,N,18.5,K",
    "$GPGSV,1,1,01,05,20,199,40",
    "$GPRMC,100000.5,A,4807.039,N,01131.001,E,10.0,45.0,010120",
    "$GPGGA,100000.5" + kGga,
    "$GPRMC,100001.0,A,4807.040,N,01131.002,E,10.0,45.0,010120",
    "$GPGGA,100001.0" + kGga,
    "$GPVTG,45.0,T,,M,10.0,N,18.5,K",
});
const double kEpoch0_s = 1577872800.0;  // 2020-01-01 10:00:00 UTC

struct Delivery {
  core::GpsFix fix;
  double at_s;                     // the clock when the poll returned it
  std::vector<std::string> nmea;   // the poll's sentences
};

/// Polls until `until_s` on the fake clock, recording each fix with the clock's time.
std::vector<Delivery> playUntil(NmeaLogSource& source, FakeClock& c, double until_s, double timeout_s = 0.05) {
  std::vector<Delivery> out;
  while (c.t_s < until_s) {
    const GpsPoll p = source.poll(timeout_s);
    EXPECT_TRUE(p.connected);
    EXPECT_TRUE(p.error.empty()) << p.error;
    for (std::size_t i = 0; i < p.fixes.size(); ++i) {
      out.push_back({p.fixes[i], c.t_s, i == 0 ? p.nmea : std::vector<std::string>{}});
    }
    if (p.fixes.empty()) {
      EXPECT_TRUE(p.nmea.empty());
    }
  }
  return out;
}

TEST(NmeaLogSource, EachFixComesOnceInTimeOrderWhenTheClockReachesIt) {
  FakeClock c;
  c.t_s = kEpoch0_s - 1.0;
  NmeaLogSource source(kLog, "test.nmea", c.clock());
  const gps::NmeaLog parsed = gps::parseNmea(kLog);
  ASSERT_EQ(parsed.fixes.size(), 3u);
  const std::vector<Delivery> got = playUntil(source, c, kEpoch0_s + 3.0);
  ASSERT_EQ(got.size(), 3u);
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].fix.utc_s, parsed.fixes[i].utc_s) << i;
    EXPECT_EQ(got[i].fix.lat_deg, parsed.fixes[i].lat_deg) << i;
    EXPECT_EQ(got[i].fix.speed_mps, parsed.fixes[i].speed_mps) << i;
    EXPECT_GE(got[i].at_s, got[i].fix.utc_s) << "fix " << i << " handed out before its time";
    // The wait stops at the fix's time, not at the end of the 50 ms timeout.
    EXPECT_LT(got[i].at_s - got[i].fix.utc_s, 1e-6) << "fix " << i << " late";
  }
  EXPECT_EQ(got[1].fix.utc_s, kEpoch0_s + 0.5);
  EXPECT_EQ(source.remaining(), 0u);
  for (const double w : c.waits_s) EXPECT_LE(w, 0.05);
}

TEST(NmeaLogSource, FixesAtOrBeforeTheClocksTimeComeWithTheFirstPollAtOnce) {
  FakeClock c;
  c.t_s = kEpoch0_s + 0.5;
  NmeaLogSource source(kLog, "test.nmea", c.clock());
  const GpsPoll first = source.poll(0.05);
  ASSERT_EQ(first.fixes.size(), 2u);
  EXPECT_EQ(first.fixes[0].utc_s, kEpoch0_s);
  EXPECT_EQ(first.fixes[1].utc_s, kEpoch0_s + 0.5);
  EXPECT_TRUE(c.waits_s.empty()) << "waited with fixes due";
  EXPECT_EQ(source.remaining(), 1u);
}

TEST(NmeaLogSource, EachEpochsSentencesComeWithItAndOnlyWellFormedOnes) {
  std::string log = kLog;
  log.insert(log.find("$GPRMC,100000.5"), "$GPGGA,100000.2,garbage*00\r\n");  // bad checksum: gpsd drops it
  FakeClock c;
  c.t_s = kEpoch0_s - 1.0;
  NmeaLogSource source(log, "test.nmea", c.clock());
  const std::vector<Delivery> got = playUntil(source, c, kEpoch0_s + 3.0);
  ASSERT_EQ(got.size(), 3u);
  const auto body = [](const std::string& s) { return s.substr(0, s.find('*')); };
  ASSERT_EQ(got[0].nmea.size(), 4u);  // RMC, GGA, VTG, GSV: no comment, no line ending
  EXPECT_EQ(body(got[0].nmea[0]), "$GPRMC,100000.0,A,4807.038,N,01131.000,E,10.0,45.0,010120");
  EXPECT_EQ(body(got[0].nmea[3]), "$GPGSV,1,1,01,05,20,199,40");
  for (const auto& d : got) {
    for (const std::string& s : d.nmea) {
      EXPECT_EQ(gps::checkSentence(s), "") << s;
      EXPECT_EQ(s.find('\r'), std::string::npos);
    }
  }
  ASSERT_EQ(got[1].nmea.size(), 2u);
  EXPECT_EQ(body(got[1].nmea[0]), "$GPRMC,100000.5,A,4807.039,N,01131.001,E,10.0,45.0,010120");
  EXPECT_EQ(got[2].nmea.size(), 3u);
}

TEST(NmeaLogSource, AfterTheLastFixAPollOnlyWaitsItsTimeout) {
  FakeClock c;
  c.t_s = kEpoch0_s + 10.0;
  NmeaLogSource source(kLog, "test.nmea", c.clock());
  ASSERT_EQ(source.poll(0.05).fixes.size(), 3u);
  EXPECT_TRUE(c.waits_s.empty());
  for (int i = 0; i < 3; ++i) {
    const GpsPoll p = source.poll(0.05);
    EXPECT_TRUE(p.fixes.empty());
    EXPECT_TRUE(p.connected);  // silence, as a receiver that stopped: the daemon judges it
  }
  EXPECT_EQ(c.waits_s, (std::vector<double>{0.05, 0.05, 0.05}));  // no busy loop, no longer wait
  EXPECT_EQ(source.describe(), "nmea:test.nmea");
}

TEST(NmeaLogSource, TheSampleFlightsLogPlaysWhollyAndAsParsed) {
  const std::string path = test::dataPath("sample_flight/gps.nmea");
  const gps::NmeaLog parsed = gps::parseNmea(test::readFile(path));
  ASSERT_GT(parsed.fixes.size(), 10u);
  FakeClock c;
  c.t_s = parsed.fixes.front().utc_s - 0.5;
  auto source = NmeaLogSource::open(path, c.clock());
  std::size_t sentences = 0;
  const std::vector<Delivery> got = playUntil(*source, c, parsed.fixes.back().utc_s + 1.0, 0.2);
  for (const auto& d : got) sentences += d.nmea.size();
  ASSERT_EQ(got.size(), parsed.fixes.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].fix.utc_s, parsed.fixes[i].utc_s) << i;
    ASSERT_GE(got[i].at_s, got[i].fix.utc_s) << i;
  }
  EXPECT_EQ(sentences, parsed.stats.lines);  // a clean log: every line once
}

std::string errorOf(auto&& f) {
  try {
    f();
  } catch (const GpsSourceError& e) {
    return e.what();
  }
  return {};
}

TEST(NmeaLogSource, AMissingOrUnusableFileIsOneLineNamingIt) {
  FakeClock c;
  std::string what = errorOf([&] { (void)NmeaLogSource::open("/nonexistent/gps.nmea", c.clock()); });
  EXPECT_EQ(what, "/nonexistent/gps.nmea: cannot read NMEA log");
  const std::string dir = test::scratchDir("nmea_log_source_bad");
  const std::string bad = test::writeFile(dir + "/gps.nmea", "$GPGGA,100000,4807.038,N*00\r\nhello\r\n");
  what = errorOf([&] { (void)NmeaLogSource::open(bad, c.clock()); });
  EXPECT_EQ(what.rfind(bad + ": no usable GPS fix in 2 lines (line 1: bad checksum", 0), 0u) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  const std::string empty = test::writeFile(dir + "/empty.nmea", "");
  EXPECT_EQ(errorOf([&] { (void)NmeaLogSource::open(empty, c.clock()); }), empty + ": no usable GPS fix in 0 lines");
}

TEST(OpenGpsSource, PicksTheLogOrGpsdFromTheConfig) {
  GpsConfig c;
  c.kind = GpsSourceKind::nmea_log;
  EXPECT_EQ(errorOf([&] { (void)openGpsSource(c); }), "gps.nmea_log: required with gps.source: nmea_log");
  c.nmea_log = test::dataPath("sample_flight/gps.nmea");
  FakeClock clock;
  EXPECT_EQ(openGpsSource(c, clock.clock())->describe(), "nmea:" + c.nmea_log);
  EXPECT_NE(errorOf([&] { (void)openGpsSource(c); }).find("needs a clock"), std::string::npos);

  c.kind = GpsSourceKind::gpsd;
  c.host = "127.0.0.1";
  c.port = test::freeLoopbackPort();
  const auto gpsd = openGpsSource(c);
  EXPECT_EQ(gpsd->describe(), "gpsd://127.0.0.1:" + std::to_string(c.port));
  const GpsPoll p = gpsd->poll(0.05);  // nobody listens: an error, never a throw
  EXPECT_FALSE(p.connected);
  EXPECT_NE(p.error.find("127.0.0.1:" + std::to_string(c.port)), std::string::npos) << p.error;
}

TEST(NmeaLogSource, AGgaOnlyLogIsDatedFromTheClockItPlaysOn) {
  // Without a date (no RMC, no ZDA) the fixes would be in 1970 and never come: they take the
  // day of the clock, here 2020-01-01 09:59:59.
  FakeClock clock;
  clock.t_s = kEpoch0_s - 1.0;
  NmeaLogSource source(lines({"$GPGGA,100000.0" + kGga, "$GPGGA,100000.5" + kGga}), "gga.nmea", clock.clock());
  ASSERT_EQ(source.remaining(), 2U);
  GpsPoll p;
  for (int i = 0; i < 5 && p.fixes.empty(); ++i) p = source.poll(1.0);
  ASSERT_EQ(p.fixes.size(), 1U);
  EXPECT_DOUBLE_EQ(p.fixes[0].utc_s, kEpoch0_s);
}

}  // namespace
}  // namespace monoalt::gpsd
