// NMEA reader tests: real receiver logs against gpsd's own decoding, and every kind of garbage.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "support/test_data.hpp"

namespace monoalt::gps {
namespace {

constexpr double kKnot_mps = 1852.0 / 3600.0;

std::string nmeaFile(const std::string& name) { return test::readFile(test::dataPath("nmea/" + name)); }

using test::splitLines;

std::int64_t microseconds(double utc_s) { return std::llround(utc_s * 1e6); }

std::string field(const std::string& sentence, std::size_t index) {
  std::size_t start = 0;
  for (std::size_t i = 0; i < index; ++i) {
    start = sentence.find(',', start);
    if (start == std::string::npos) return "";
    ++start;
  }
  return sentence.substr(start, sentence.find_first_of(",*", start) - start);
}

// ---- gpsd's expected output (.chk): TPV reports, by plain string extraction --------------

/// A number after "key": in a gpsd JSON line, NaN if absent.
double jsonNumber(const std::string& line, const std::string& key) {
  const std::size_t at = line.find("\"" + key + "\":");
  if (at == std::string::npos) return core::kNaN;
  return std::stod(line.substr(at + key.size() + 3));
}

/// "2015-10-10T09:12:32.000Z" as integer microseconds since 1970; -1 if absent.
std::int64_t jsonTime(const std::string& line) {
  const std::size_t at = line.find("\"time\":\"");
  if (at == std::string::npos) return -1;
  const std::string t = line.substr(at + 8, 24);
  const auto num = [&](std::size_t pos, std::size_t len) { return std::stoi(t.substr(pos, len)); };
  const std::int64_t days =
      core::daysFromCivil(num(0, 4), static_cast<unsigned>(num(5, 2)), static_cast<unsigned>(num(8, 2)));
  const std::int64_t tod_ms = ((num(11, 2) * 60 + num(14, 2)) * 60 + num(17, 2)) * 1000 + num(20, 3);
  return days * 86'400'000'000 + tod_ms * 1000;
}

struct Tpv {
  std::size_t line = 0;
  std::int64_t utc_us = -1;
  std::string tod;  // hhmmss, to match against the sentences gpsd had read
  double lat = core::kNaN;
  double lon = core::kNaN;
  double alt_msl = core::kNaN;
  double speed = core::kNaN;
  double track = core::kNaN;
  // gpsd reports whatever it last decoded, and fills in values it computes itself (this
  // boat's log has TPVs with a speed made from position differences before its RMC arrives).
  // A value is compared only when the sentence it comes from belongs to the TPV's epoch.
  bool speed_from_epoch = false;  // the last RMC before this TPV has its time
  bool alt_from_epoch = false;    // the last GGA before this TPV has its time
  bool ours = false;              // a GGA or RMC has its time (gpsd also dates epochs from GLL)
  // The GGA, RMC or GLL of this TPV's epoch that gpsd read last before it: whose position it
  // reports (gpsd keeps the latest).
  std::string position_sentence;
};

std::vector<Tpv> readTpvs(const std::string& chk) {
  std::vector<Tpv> out;
  std::set<std::string> decoded_tods;
  for (const std::string& line : splitLines(chk)) {
    if (line.size() > 6 && line[0] == '$' &&
        (line.compare(3, 4, "RMC,") == 0 || line.compare(3, 4, "GGA,") == 0)) {
      decoded_tods.insert(field(line, 1).substr(0, 6));
    }
  }
  std::string last_rmc_tod;
  std::string last_gga_tod;
  std::string last_position;  // the last GGA, RMC or GLL line
  std::string last_position_tod;
  std::size_t n = 0;
  for (const std::string& line : splitLines(chk)) {
    ++n;
    if (line.size() > 6 && line[0] == '$' && (line.compare(3, 4, "RMC,") == 0 || line.compare(3, 4, "GGA,") == 0)) {
      last_position = line;
      last_position_tod = field(line, 1).substr(0, 6);
    }
    if (line.size() > 6 && line[0] == '$' && line.compare(3, 4, "GLL,") == 0) {
      last_position = line;
      last_position_tod = field(line, 5).substr(0, 6);
    }
    if (line.size() > 6 && line[0] == '$' && line.compare(3, 4, "RMC,") == 0)
      last_rmc_tod = field(line, 1).substr(0, 6);
    if (line.size() > 6 && line[0] == '$' && line.compare(3, 4, "GGA,") == 0)
      last_gga_tod = field(line, 1).substr(0, 6);
    if (line.rfind("{\"class\":\"TPV\"", 0) != 0) continue;
    Tpv t;
    t.line = n;
    t.utc_us = jsonTime(line);
    if (t.utc_us < 0) continue;  // gpsd reports no time before the first dated sentence
    const std::size_t at = line.find("\"time\":\"");
    t.tod = line.substr(at + 19, 2) + line.substr(at + 22, 2) + line.substr(at + 25, 2);
    t.lat = jsonNumber(line, "lat");
    t.lon = jsonNumber(line, "lon");
    t.alt_msl = jsonNumber(line, "altMSL");
    t.speed = jsonNumber(line, "speed");
    t.track = jsonNumber(line, "track");
    t.speed_from_epoch = last_rmc_tod == t.tod;
    t.alt_from_epoch = last_gga_tod == t.tod;
    t.ours = decoded_tods.count(t.tod) > 0;
    if (last_position_tod == t.tod) t.position_sentence = last_position;
    out.push_back(t);
  }
  return out;
}

struct GpsdCase {
  const char* log;
  double position_tol_deg;
  double speed_tol_mps;
  std::size_t not_in_gpsd;  // our epochs gpsd has no TPV for
  std::size_t gll_only;     // gpsd epochs dated by a GLL alone (beside GGA/RMC, a GLL adds only to its epoch)
  bool gpsd_uses_gll;       // some TPV positions come from a GLL (gpsd reports the last position read)
  const char* why;
};

void PrintTo(const GpsdCase& c, std::ostream* os) { *os << c.log; }

class AgainstGpsd : public ::testing::TestWithParam<GpsdCase> {};

TEST_P(AgainstGpsd, EveryTpvHasOurFixWithTheSameValues) {
  const GpsdCase& c = GetParam();
  SCOPED_TRACE(c.why);
  const NmeaLog log = parseNmea(nmeaFile(c.log));
  EXPECT_EQ(log.stats.rejected(), 0u);
  EXPECT_TRUE(log.issues.empty());
  std::map<std::int64_t, const core::GpsFix*> by_time;
  for (const core::GpsFix& f : log.fixes) by_time[microseconds(f.utc_s)] = &f;

  const std::vector<Tpv> tpvs = readTpvs(nmeaFile(std::string(c.log) + ".chk"));
  ASSERT_GT(tpvs.size(), 5u);
  std::set<std::int64_t> times;
  std::size_t positions = 0;
  std::size_t sentence_positions = 0;
  std::size_t gll_positions = 0;
  std::size_t speeds = 0;
  std::size_t tracks = 0;
  for (const Tpv& t : tpvs) {
    SCOPED_TRACE("chk line " + std::to_string(t.line));
    if (!t.ours) continue;
    times.insert(t.utc_us);
    const auto it = by_time.find(t.utc_us);
    ASSERT_NE(it, by_time.end()) << "no fix at gpsd's time";
    const core::GpsFix& f = *it->second;
    if (!std::isnan(t.lat)) {
      ASSERT_TRUE(f.has_position);
      EXPECT_NEAR(f.lat_deg, t.lat, c.position_tol_deg);
      EXPECT_NEAR(f.lon_deg, t.lon, c.position_tol_deg);
      ++positions;
    }
    // Whichever sentence gpsd took the position from, we decode it alike to 1e-6 degree.
    if (!std::isnan(t.lat) && !t.position_sentence.empty()) {
      SCOPED_TRACE(t.position_sentence);
      const NmeaLog alone = parseNmea(t.position_sentence + "\n");
      ASSERT_EQ(alone.fixes.size(), 1u);
      ASSERT_TRUE(alone.fixes[0].has_position);
      EXPECT_NEAR(alone.fixes[0].lat_deg, t.lat, 1e-6);
      EXPECT_NEAR(alone.fixes[0].lon_deg, t.lon, 1e-6);
      ++sentence_positions;
      gll_positions += t.position_sentence.compare(3, 3, "GLL") == 0 ? 1 : 0;
    }
    if (t.alt_from_epoch && !std::isnan(t.alt_msl)) {
      EXPECT_NEAR(f.alt_msl_m, t.alt_msl, 1e-6);
    }
    if (!t.speed_from_epoch) continue;
    if (!std::isnan(t.speed)) {
      EXPECT_NEAR(f.speed_mps, t.speed, c.speed_tol_mps);
      ++speeds;
    }
    if (!std::isnan(t.track)) {
      EXPECT_NEAR(f.course_deg, t.track, 0.01);
      ++tracks;
    } else {
      EXPECT_TRUE(std::isnan(f.course_deg)) << "gpsd has no track, we have " << f.course_deg;
    }
  }
  // gpsd reported every epoch of ours but the known exceptions, and the comparisons above ran.
  std::size_t not_in_gpsd = 0;
  for (const core::GpsFix& f : log.fixes) not_in_gpsd += times.count(microseconds(f.utc_s)) == 0 ? 1 : 0;
  EXPECT_EQ(not_in_gpsd, c.not_in_gpsd);
  std::set<std::int64_t> gll_times;
  for (const Tpv& t : tpvs) {
    if (!t.ours) gll_times.insert(t.utc_us);
  }
  EXPECT_EQ(gll_times.size(), c.gll_only);
  EXPECT_GE(positions, times.size());
  EXPECT_GE(sentence_positions, times.size());
  EXPECT_EQ(gll_positions > 0, c.gpsd_uses_gll) << gll_positions << " TPVs with a GLL position";
  EXPECT_GE(speeds, times.size());
  if (std::string(c.log).find("static") == std::string::npos) {
    EXPECT_GE(tracks, times.size());
  }
}

INSTANTIATE_TEST_SUITE_P(
    RealLogs, AgainstGpsd,
    ::testing::Values(
        GpsdCase{"nmea_car_ublox8_navilock_nl8002u.log", 1e-6, 0.01, 0, 0, true,
                 "u-blox 8: GGA, RMC and GLL agree; both we and gpsd read the knots (2 decimals)"},
        GpsdCase{"nmea_static_ublox_neo_m9n.log", 1e-6, 0.01, 0, 0, true,
                 "u-blox M9N: we read VTG km/h (3 decimals), gpsd knots (3 decimals): < 0.0004 m/s apart"},
        // gpsd reports this chartplotter's GLL position, which it fills from a different
        // solution than GGA (up to 3.8e-5 deg apart in this log); our fixes keep to GGA, one
        // solution from epoch to epoch (see the test below), and decode its GLL as gpsd does,
        // to 1e-6 degree. Its RMC/VTG print one decimal: we read the finer km/h field, gpsd the
        // knots field, and two roundings of one speed differ by at most 0.5 * (0.1 kn + 0.1 km/h).
        // gpsd has no TPV for 09:47:36 (GGA only, before any date) nor for 09:48:16 (whose GLL
        // the chartplotter stamped 09:48:17); the log ends with a lone GLL at 09:50:04.
        GpsdCase{"nmea_boat_bandg_zeus9.log", 4e-5, 0.5 * (0.1 * kKnot_mps + 0.1 / 3.6) + 0.0005, 2, 1, true,
                 "B&G Zeus 9: gpsd uses GLL positions and VTG knots"}),
    [](const ::testing::TestParamInfo<GpsdCase>& param_info) {
      const std::string name = param_info.param.log;
      return name.substr(5, name.find('_', 5) - 5);
    });

TEST(NmeaRealLogs, BoatUsesGgaPositionAndDatesTheEpochBeforeTheFirstRmc) {
  const NmeaLog log = parseNmea(nmeaFile("nmea_boat_bandg_zeus9.log"));
  // 148 distinct GGA/RMC times, 09:47:36 to 09:50:03; the first (GGA only) precedes any RMC.
  ASSERT_EQ(log.fixes.size(), 148u);
  const core::GpsFix& first = log.fixes.front();
  EXPECT_EQ(microseconds(first.utc_s), microseconds(core::utcSeconds(2018, 8, 20, 9 * 3600 + 47 * 60 + 36)));
  EXPECT_EQ(microseconds(log.fixes.back().utc_s),
            microseconds(core::utcSeconds(2018, 8, 20, 9 * 3600 + 50 * 60 + 3)));
  // $GPGGA,094736,5251.0094,N,00518.8172,E,1,12,0.60,-4,M,...
  EXPECT_DOUBLE_EQ(first.lat_deg, 52.0 + 51.0094 / 60.0);
  EXPECT_DOUBLE_EQ(first.lon_deg, 5.0 + 18.8172 / 60.0);
  EXPECT_DOUBLE_EQ(first.alt_msl_m, -4.0);
  EXPECT_EQ(first.quality, 1);
  EXPECT_EQ(first.satellites, 12);
  EXPECT_DOUBLE_EQ(first.hdop, 0.60);
  EXPECT_TRUE(std::isnan(first.speed_mps));
  // 09:47:37: GGA 5251.0085 wins over RMC 5251.0093; VTG's 10.4 km/h is finer than 5.6 kn.
  const core::GpsFix& second = log.fixes[1];
  EXPECT_DOUBLE_EQ(second.lat_deg, 52.0 + 51.0085 / 60.0);
  EXPECT_DOUBLE_EQ(second.speed_mps, 10.4 / 3.6);
  EXPECT_DOUBLE_EQ(second.course_deg, 230.5);
  for (std::size_t i = 1; i < log.fixes.size(); ++i) EXPECT_GT(log.fixes[i].utc_s, log.fixes[i - 1].utc_s);
}

TEST(NmeaRealLogs, GarminCrlfLogWithoutVtg) {
  const std::string text = nmeaFile("nmea_car_garmin_geko301_regensburg.nmea");
  ASSERT_NE(text.find("\r\n"), std::string::npos) << "the file is CRLF";
  std::set<std::string> rmc_times;
  std::size_t non_empty = 0;
  for (const std::string& line : splitLines(text)) {
    if (line.empty()) continue;
    ++non_empty;
    if (line.rfind("$GPRMC,", 0) == 0 && !field(line, 1).empty()) rmc_times.insert(field(line, 1));
  }
  const NmeaLog log = parseNmea(text);
  EXPECT_EQ(log.stats.rejected(), 0u);
  EXPECT_TRUE(log.issues.empty());
  EXPECT_EQ(log.stats.lines, non_empty);
  EXPECT_EQ(log.stats.comments, 0u);
  EXPECT_EQ(log.stats.lines, log.stats.used + log.stats.other_sentences);
  EXPECT_EQ(rmc_times.size(), 775u);
  EXPECT_EQ(log.fixes.size(), rmc_times.size());
  ASSERT_FALSE(log.fixes.empty());
  EXPECT_EQ(microseconds(log.fixes.front().utc_s),
            microseconds(core::utcSeconds(2010, 4, 11, 16 * 3600 + 57 * 60 + 44)));
  EXPECT_EQ(microseconds(log.fixes.back().utc_s),
            microseconds(core::utcSeconds(2010, 4, 11, 17 * 3600 + 24 * 60)));
  double max_speed = 0.0;
  std::size_t without_position = 0;
  for (const core::GpsFix& f : log.fixes) {
    if (!std::isnan(f.speed_mps)) max_speed = std::max(max_speed, f.speed_mps);
    if (!f.has_position) {
      ++without_position;
      EXPECT_TRUE(std::isnan(f.lat_deg));
    }
  }
  EXPECT_DOUBLE_EQ(max_speed, 56.4 * kKnot_mps);  // SOURCES.md: max 56.4 kn
  EXPECT_EQ(without_position, 1u);                // $GPRMC,170514,V,... with an empty GGA
}

TEST(NmeaRealLogs, EveryLineIsCountedOnce) {
  for (const char* name : {"nmea_boat_bandg_zeus9.log", "nmea_car_ublox8_navilock_nl8002u.log",
                           "nmea_static_ublox_neo_m9n.log"}) {
    SCOPED_TRACE(name);
    const std::string text = nmeaFile(name);
    std::size_t comments = 0;
    std::size_t sentences = 0;
    std::size_t ours = 0;
    for (const std::string& line : splitLines(text)) {
      if (line.empty()) continue;
      if (line[0] == '#') {
        ++comments;
        continue;
      }
      ++sentences;
      if (line.size() > 6 && (line.compare(3, 3, "GGA") == 0 || line.compare(3, 3, "RMC") == 0 ||
                              line.compare(3, 3, "VTG") == 0 || line.compare(3, 3, "ZDA") == 0 ||
                              line.compare(3, 3, "GLL") == 0)) {
        ++ours;
      }
    }
    const NmeaLog log = parseNmea(text);
    EXPECT_EQ(log.stats.comments, comments);
    EXPECT_EQ(log.stats.lines, sentences);
    EXPECT_EQ(log.stats.used, ours);
    EXPECT_EQ(log.stats.other_sentences, sentences - ours);
  }
}

// ---- checksums ---------------------------------------------------------------------------

TEST(NmeaChecksum, WithChecksumAndCheckSentence) {
  // The classic GGA example from the NMEA literature, checksum 47.
  const std::string body = "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
  EXPECT_EQ(withChecksum(body), body + "*47");
  EXPECT_EQ(checkSentence(body + "*47"), "");
  EXPECT_EQ(checkSentence("$GNTXT,01,01,02,u-blox AG - www.u-blox.com*4E"), "");
  EXPECT_EQ(checkSentence("$GNTXT,01,01,02,u-blox AG - www.u-blox.com*4e"), "") << "hex in either case";
  EXPECT_EQ(checkSentence(body + "*47\r\n"), "") << "a line ending is tolerated";
  EXPECT_EQ(checkSentence(body + "*48"), "bad checksum (got 48, computed 47)");
  EXPECT_EQ(checkSentence(body), "missing checksum");
  EXPECT_NE(checkSentence(body + "*4").find("truncated"), std::string::npos);
  EXPECT_NE(checkSentence(body + "*").find("truncated"), std::string::npos);
  EXPECT_NE(checkSentence(body + "*4G").find("not hex"), std::string::npos);
  EXPECT_NE(checkSentence(body + "*471").find("after the checksum"), std::string::npos);
  EXPECT_NE(checkSentence(body.substr(1) + "*47").find("'$'"), std::string::npos);
  EXPECT_NE(checkSentence("$GPGGA,12\x01"
                          "3519*47")
                .find("non-printable byte 0x01 at column 10"),
            std::string::npos);
  EXPECT_EQ(checkSentence(""), "empty sentence");
  // '!' sentences (AIS) are covered the same way: everything after the start character.
  const std::string ais = ",1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0";
  EXPECT_EQ(withChecksum("!AIVDM" + ais).substr(1), withChecksum("$AIVDM" + ais).substr(1));
  EXPECT_EQ(checkSentence(withChecksum("!AIVDM" + ais)), "");
}

// ---- decoding rules on synthetic sentences -----------------------------------------------

std::string lines(std::initializer_list<std::string> bodies) {
  std::string out;
  for (const std::string& b : bodies) out += (b.empty() || b[0] == '#' ? b : withChecksum(b)) + "\n";
  return out;
}

/// Reading without plausibility bounds: for tests of the decoding whose epochs jump the globe.
NmeaParams decodeOnly() {
  NmeaParams p;
  p.plausibility.max_speed_mps = p.plausibility.max_accel_mps2 = std::numeric_limits<double>::infinity();
  return p;
}

double utcOf(int y, int m, int d, int hh, int mm, double ss) {
  return core::utcSeconds(y, m, d, hh * 3600.0 + mm * 60.0 + ss);
}

TEST(NmeaDecode, GgaRmcVtgFieldsAndUnits) {
  const NmeaLog log = parseNmea(lines({
                                    "$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
                                    "$GPRMC,123519,A,4807.038,N,01131.000,E,022.4,084.4,230394,003.1,W",
                                    "$GPVTG,084.4,T,087.5,M,022.4,N,041.5,K",  // same decimals: km/h is the finer field
                                    "$GNRMC,123520.50,A,3348.123,S,15112.456,W,001.23,359.9,230394,,,A,V",
                                    "$GNVTG,359.9,T,,M,001.23,N,02.3,K,A",  // knots carry more digits here: knots
                                }),
                                decodeOnly());
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_EQ(log.stats.used, 5u);
  const core::GpsFix& a = log.fixes[0];
  EXPECT_EQ(microseconds(a.utc_s), microseconds(utcOf(1994, 3, 23, 12, 35, 19)));
  EXPECT_TRUE(a.has_position);
  EXPECT_DOUBLE_EQ(a.lat_deg, 48.0 + 7.038 / 60.0);
  EXPECT_DOUBLE_EQ(a.lon_deg, 11.0 + 31.0 / 60.0);
  EXPECT_DOUBLE_EQ(a.alt_msl_m, 545.4);
  EXPECT_EQ(a.quality, 1);
  EXPECT_EQ(a.satellites, 8);
  EXPECT_DOUBLE_EQ(a.hdop, 0.9);
  EXPECT_DOUBLE_EQ(a.speed_mps, 41.5 / 3.6);
  EXPECT_DOUBLE_EQ(a.course_deg, 84.4);
  const core::GpsFix& b = log.fixes[1];
  EXPECT_EQ(microseconds(b.utc_s), microseconds(utcOf(1994, 3, 23, 12, 35, 20.5)));
  EXPECT_DOUBLE_EQ(b.lat_deg, -(33.0 + 48.123 / 60.0));
  EXPECT_DOUBLE_EQ(b.lon_deg, -(151.0 + 12.456 / 60.0));
  EXPECT_TRUE(std::isnan(b.alt_msl_m)) << "no GGA in this epoch";
  EXPECT_EQ(b.quality, 0);
  EXPECT_DOUBLE_EQ(b.speed_mps, 1.23 * kKnot_mps);
  EXPECT_DOUBLE_EQ(b.course_deg, 359.9);
}

TEST(NmeaDecode, FractionalSecondsAreExact) {
  const NmeaLog log = parseNmea(lines({
      "$GPRMC,091232.000,A,4813.0535,N,00824.8697,E,0.00,0.00,101015,,,A",
      "$GPGGA,123519.45,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GPGGA,123519.456789,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
  }));
  ASSERT_EQ(log.fixes.size(), 3u);
  const std::int64_t day_us = core::daysFromCivil(2015, 10, 10) * 86'400'000'000;
  // The nearest double to the exact time, not an accumulation of float steps.
  EXPECT_EQ(log.fixes[0].utc_s, static_cast<double>(day_us + 33'152'000'000) / 1e6);
  EXPECT_EQ(log.fixes[1].utc_s, static_cast<double>(day_us + 45'319'450'000) / 1e6);
  EXPECT_EQ(log.fixes[2].utc_s, static_cast<double>(day_us + 45'319'456'789) / 1e6);
}

TEST(NmeaDecode, AnyTalkerAndOtherSentences) {
  const NmeaLog log = parseNmea(lines({
      "$GPGGA,100000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GNGGA,100001,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GLGGA,100002,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GAGGA,100003,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GBGGA,100004,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$BDGGA,100005,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1",
      "$PGRME,5.5,M,7.0,M,8.9,M",
      "!AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0",
      "$GPZDA,100005.00,11,07,2020,00,00",
  }));
  EXPECT_EQ(log.fixes.size(), 6u);
  EXPECT_EQ(log.stats.used, 7u);  // the ZDA dates them
  EXPECT_EQ(log.stats.other_sentences, 3u);
  EXPECT_EQ(microseconds(log.fixes[0].utc_s), microseconds(utcOf(2020, 7, 11, 10, 0, 0)));
  EXPECT_EQ(log.stats.rejected(), 0u);
}

TEST(NmeaDecode, ValidityFlags) {
  const NmeaLog log = parseNmea(lines({
      // GGA quality 0: the position is not trusted, even if printed.
      "$GPGGA,100000,4807.038,N,01131.000,E,0,00,,,M,,M,,",
      // RMC status V: no position and no speed.
      "$GPRMC,100001,V,4807.038,N,01131.000,E,5.0,90.0,010120,,,N",
      // RMC mode N (NMEA 2.3) with status A: no fix either.
      "$GPRMC,100002,A,4807.038,N,01131.000,E,5.0,90.0,010120,,,N",
      // u-blox's trailing navigational status 'V' does not invalidate a good fix.
      "$GNRMC,100003,A,4807.038,N,01131.000,E,5.0,90.0,010120,,,A,V",
      // VTG mode N: no speed.
      "$GPGGA,100004,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GPVTG,90.0,T,,M,5.0,N,9.3,K,N",
      // Empty fields are absent, not zero.
      "$GPGGA,100005,4807.038,N,01131.000,E,1,,,,M,,M,,",
  }));
  ASSERT_EQ(log.fixes.size(), 6u);
  EXPECT_EQ(log.stats.rejected(), 0u);
  EXPECT_FALSE(log.fixes[0].has_position);
  EXPECT_TRUE(std::isnan(log.fixes[0].lat_deg));
  EXPECT_FALSE(log.fixes[1].has_position);
  EXPECT_TRUE(std::isnan(log.fixes[1].speed_mps));
  EXPECT_FALSE(log.fixes[2].has_position);
  EXPECT_TRUE(log.fixes[3].has_position);
  EXPECT_DOUBLE_EQ(log.fixes[3].speed_mps, 5.0 * kKnot_mps);
  EXPECT_TRUE(log.fixes[4].has_position);
  EXPECT_TRUE(std::isnan(log.fixes[4].speed_mps));
  EXPECT_TRUE(log.fixes[5].has_position);
  EXPECT_EQ(log.fixes[5].satellites, 0);
  EXPECT_TRUE(std::isnan(log.fixes[5].hdop));
  EXPECT_TRUE(std::isnan(log.fixes[5].alt_msl_m));
  // 2020-01-01 comes from the RMCs; the GGA epoch before them takes it too.
  EXPECT_EQ(microseconds(log.fixes[0].utc_s), microseconds(utcOf(2020, 1, 1, 10, 0, 0)));
}

TEST(NmeaDecode, EpochsMergeAndGgaPositionWins) {
  const NmeaLog log =
      parseNmea(lines({
                    "$GPRMC,100000,A,4807.000,N,01131.000,E,10.0,45.0,010120",
                    "$GPGGA,100000,4807.100,N,01131.100,E,1,08,0.9,545.4,M,46.9,M,,", "$GPGSV,1,1,01,05,20,199,40",
                    "$GPVTG,46.0,T,,M,,N,18.6,K",  // VTG joins the open epoch; km/h (1 decimal) beats 10.0 kn
                    "$GPRMC,100001,A,4807.200,N,01131.200,E,10.0,45.0,010120",  // RMC only: its position
                }),
                decodeOnly());
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_DOUBLE_EQ(log.fixes[0].lat_deg, 48.0 + 7.1 / 60.0);
  EXPECT_DOUBLE_EQ(log.fixes[0].speed_mps, 18.6 / 3.6);
  EXPECT_DOUBLE_EQ(log.fixes[0].course_deg, 46.0);
  EXPECT_DOUBLE_EQ(log.fixes[1].lat_deg, 48.0 + 7.2 / 60.0);
  EXPECT_DOUBLE_EQ(log.fixes[1].speed_mps, 10.0 * kKnot_mps);
  EXPECT_EQ(log.fix_lines, (std::vector<std::size_t>{1, 5}));  // each epoch's first sentence
}

TEST(NmeaDecode, VtgBeforeAnyEpochAndLegacyVtg) {
  const NmeaLog log = parseNmea(lines({
      "$GPVTG,46.0,T,,M,10.0,N,18.5,K",  // no epoch to join: decoded, then dropped
      "$GPGGA,100000,4807.100,N,01131.100,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GPVTG,054.7,034.4,005.5,010.2",  // NMEA 1.x: no unit letters
  }));
  ASSERT_EQ(log.fixes.size(), 1u);
  EXPECT_EQ(log.stats.used, 3u);
  EXPECT_DOUBLE_EQ(log.fixes[0].speed_mps, 10.2 / 3.6);
  EXPECT_DOUBLE_EQ(log.fixes[0].course_deg, 54.7);
}

TEST(NmeaDates, NoRmcMeans1970) {
  const NmeaLog log = parseNmea(lines({"$GPGGA,120000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"}));
  ASSERT_EQ(log.fixes.size(), 1u);
  EXPECT_EQ(log.fixes[0].utc_s, 43200.0);
}

TEST(NmeaDates, MidnightRolloverForwardAndBeforeTheFirstRmc) {
  const std::string gga = ",4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
  const NmeaLog log = parseNmea(lines({
      "$GPGGA,235958" + gga,  // before the first RMC, which is already on the next day
      "$GPGGA,235959" + gga, "$GPRMC,000000,A,4807.038,N,01131.000,E,1.0,45.0,010100", "$GPGGA,000001" + gga,
      "$GPRMC,000002,A,4807.038,N,01131.000,E,1.0,45.0,311299",  // back by a day: skipped
      "$GPRMC,235959,A,4807.038,N,01131.000,E,1.0,45.0,310100",  // forward by a month: fine
      "$GPGGA,000000.5" + gga,  // no date of its own: the next day, 2000-02-01
  }));
  std::vector<std::int64_t> got;
  for (const core::GpsFix& f : log.fixes) got.push_back(microseconds(f.utc_s));
  const std::vector<std::int64_t> want = {
      microseconds(utcOf(1999, 12, 31, 23, 59, 58)), microseconds(utcOf(1999, 12, 31, 23, 59, 59)),
      microseconds(utcOf(2000, 1, 1, 0, 0, 0)),      microseconds(utcOf(2000, 1, 1, 0, 0, 1)),
      microseconds(utcOf(2000, 1, 31, 23, 59, 59)),  microseconds(utcOf(2000, 2, 1, 0, 0, 0.5))};
  EXPECT_EQ(got, want);
  EXPECT_EQ(log.stats.time_backwards, 1u);
  ASSERT_EQ(log.issues.size(), 1u);
  EXPECT_EQ(log.issues[0].line, 5u);
  EXPECT_EQ(log.issues[0].what,
            "time went backwards (1999-12-31 00:00:02.000 after 2000-01-01 00:00:01.000)");
}

TEST(NmeaDates, TimeGoingBackwardsOrRepeatingIsSkipped) {
  const std::string gga = ",4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";
  const NmeaLog log = parseNmea(lines({
      "$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,45.0,010120",
      "$GPGGA,100000" + gga,
      "$GPGGA,100001" + gga,
      "$GPGGA,100000.5" + gga,  // backwards
      "$GPGGA,100002" + gga,
      "$GPRMC,,V,,,,,,,010120,,,N",  // no time: closes the epoch
      "$GPGGA,100002" + gga,         // the same time again, not adjacent: a repeat
      "$GPGGA,100003" + gga,
  }));
  ASSERT_EQ(log.fixes.size(), 4u);
  for (std::size_t i = 1; i < log.fixes.size(); ++i) EXPECT_GT(log.fixes[i].utc_s, log.fixes[i - 1].utc_s);
  EXPECT_EQ(microseconds(log.fixes[3].utc_s), microseconds(utcOf(2020, 1, 1, 10, 0, 3)));
  EXPECT_EQ(log.fix_lines, (std::vector<std::size_t>{1, 3, 5, 8}));  // skipped epochs have none
  EXPECT_EQ(log.stats.time_backwards, 2u);
  EXPECT_EQ(log.stats.used, 8u - 2u);
  ASSERT_EQ(log.issues.size(), 2u);
  EXPECT_EQ(log.issues[0].line, 4u);
  EXPECT_NE(log.issues[0].what.find("backwards (10:00:00.500 after 10:00:01.000)"), std::string::npos)
      << log.issues[0].what;
  EXPECT_EQ(log.issues[1].line, 7u);
  EXPECT_NE(log.issues[1].what.find("repeated"), std::string::npos) << log.issues[1].what;
}

// ---- garbage -----------------------------------------------------------------------------

TEST(NmeaGarbage, EachKindLandsInItsCounterWithItsLineNumber) {
  static constexpr char kBinary[] = "$GP\x00\xff\x13garbage*00";
  const std::string good = withChecksum("$GPGGA,100000,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
  const std::string rmc = withChecksum("$GPRMC,100001,A,4807.038,N,01131.000,E,1.0,45.0,010120");
  std::string bad_sum = good;
  bad_sum[bad_sum.size() - 1] = bad_sum.back() == '0' ? '1' : '0';
  const std::vector<std::string> input = {
      "# a gpsd-style header",                                                 // 1 comment
      good + "\r",                                                             // 2 used (CRLF)
      bad_sum,                                                                 // 3 bad checksum
      good.substr(0, good.find('*')),                                          // 4 missing checksum
      good.substr(0, good.size() - 1),                                         // 5 '*4': truncated
      withChecksum("$GPGGA,100002,4807.038,N"),                                // 6 few fields: truncated
      withChecksum("$GPGGA,100003,4807.038,X,01131.000,E,1,08,0.9,,M,,M,,"),   // 7 hemisphere X
      withChecksum("$GPRMC,100004,A,4807.038,N,01131.000,E,1.O,45.0,010120"),  // 8 letter O in a number
      std::string(kBinary, sizeof kBinary - 1),                                // 9 binary junk
      "",                                                                      // 10 empty
      "$GPRMC,100005,A,48",                                                    // 11 cut mid-way
      "GPGGA,100006,no dollar*11",                                             // 12 no '$'
      withChecksum("$GPGSV,1,1,01,05,20,199,40"),                              // 13 other
      withChecksum("$GPRMC,1000xx,A,4807.038,N,01131.000,E,1.0,45.0,010120"),  // 14 bad time
      rmc,                                                                     // 15 used, no newline
  };
  std::string text;
  for (std::size_t i = 0; i < input.size(); ++i) text += input[i] + (i + 1 < input.size() ? "\n" : "");
  const NmeaLog log = parseNmea(text);
  const NmeaStats& s = log.stats;
  EXPECT_EQ(s.comments, 1u);
  EXPECT_EQ(s.lines, 13u);
  EXPECT_EQ(s.used, 2u);
  EXPECT_EQ(s.other_sentences, 1u);
  EXPECT_EQ(s.bad_checksum, 1u);
  EXPECT_EQ(s.missing_checksum, 2u);
  EXPECT_EQ(s.truncated, 2u);
  EXPECT_EQ(s.malformed, 5u);
  EXPECT_EQ(s.time_backwards, 0u);
  EXPECT_EQ(s.rejected(), 10u);
  EXPECT_EQ(s.lines, s.used + s.other_sentences + s.rejected());
  std::vector<std::size_t> issue_lines;
  for (const NmeaIssue& i : log.issues) issue_lines.push_back(i.line);
  EXPECT_EQ(issue_lines, (std::vector<std::size_t>{3, 4, 5, 6, 7, 8, 9, 11, 12, 14}));
  ASSERT_EQ(log.issues.size(), 10u);
  EXPECT_NE(log.issues[0].what.find("bad checksum (got"), std::string::npos);
  EXPECT_NE(log.issues[3].what.find("GGA: 3 fields"), std::string::npos) << log.issues[3].what;
  EXPECT_NE(log.issues[4].what.find("hemisphere"), std::string::npos) << log.issues[4].what;
  EXPECT_NE(log.issues[5].what.find("speed '1.O'"), std::string::npos) << log.issues[5].what;
  EXPECT_NE(log.issues[6].what.find("non-printable byte 0x00 at column 4"), std::string::npos)
      << log.issues[6].what;
  EXPECT_NE(log.issues[9].what.find("time"), std::string::npos) << log.issues[9].what;
  // The two good epochs survive untouched.
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_EQ(microseconds(log.fixes[1].utc_s), microseconds(utcOf(2020, 1, 1, 10, 0, 1)));
}

TEST(NmeaGarbage, OutOfRangeValuesAreMalformed) {
  const std::string tail = ",1,08,0.9,545.4,M,46.9,M,,";
  for (const std::string& body : std::vector<std::string>{
           "$GPGGA,246000,4807.038,N,01131.000,E" + tail,                   // hour 24
           "$GPGGA,100000,9107.038,N,01131.000,E" + tail,                   // latitude 91
           "$GPGGA,100000,4867.038,N,01131.000,E" + tail,                   // 67 minutes
           "$GPGGA,100000,4807.038,N,18131.000,E" + tail,                   // longitude 181
           "$GPGGA,100000,4807.038,N,01131.000,E,1,08,0.9,5e2,M,46.9,M,,",  // exponent
           "$GPGGA,100000,4807.038,N,01131.000,E,1,08,nan,545.4,M,46.9,M,,",
           "$GPGGA,100000,4807.038,N,01131.000,E,-1,08,0.9,545.4,M,46.9,M,,",
           "$GPGGA,100000,4807.038,N,01131.000,E,1,08,0.9,545.4,F,46.9,M,,",  // feet
           "$GPRMC,100000,X,4807.038,N,01131.000,E,1.0,45.0,010120",          // status X
           "$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,45.0,320120",          // 32 January
           "$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,45.0,290221",          // 29 Feb 2021
           "$GPRMC,100000,A,4807.038,N,01131.000,E,-1.0,45.0,010120",         // negative speed
           "$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,361.0,010120",         // course 361
           "$GPVTG,45.0,X,,M,1.0,N,1.9,K",                                    // reference X
           "$GPVTG,45.0,T,,M,1.0,N,1.9,M",                                    // unit M
           "$GP GGA,100000,4807.038,N,01131.000,E" + tail,                    // blank in address
       }) {
    SCOPED_TRACE(body);
    const NmeaLog log = parseNmea(withChecksum(body) + "\n");
    EXPECT_EQ(log.stats.malformed, 1u);
    EXPECT_EQ(log.stats.used, 0u);
    EXPECT_TRUE(log.fixes.empty());
    ASSERT_EQ(log.issues.size(), 1u);
    EXPECT_EQ(log.issues[0].line, 1u);
  }
  // ...but 360.0 is north, and 29 February 2020 exists.
  const NmeaLog ok = parseNmea(lines({"$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,360.0,290220"}));
  ASSERT_EQ(ok.fixes.size(), 1u);
  EXPECT_EQ(ok.fixes[0].course_deg, 0.0);
}

TEST(NmeaGarbage, IssuesAreCappedButEverythingIsCounted) {
  std::string text;
  for (int i = 0; i < 50; ++i) text += "$GPGGA,100000,4807.038,N*00\n";
  NmeaParams params;
  params.max_issues = 7;
  const NmeaLog log = parseNmea(text, params);
  EXPECT_EQ(log.stats.bad_checksum, 50u);
  ASSERT_EQ(log.issues.size(), 7u);
  for (std::size_t i = 0; i < 7; ++i) EXPECT_EQ(log.issues[i].line, i + 1);
  EXPECT_EQ(parseNmea(text).issues.size(), 20u) << "default max_issues";
}

TEST(NmeaGarbage, RandomBytesNeverCrashOrProduceFixes) {
  std::mt19937 rng(20240501);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int round = 0; round < 20; ++round) {
    std::string junk(20'000, '\0');
    for (char& c : junk) c = static_cast<char>(byte(rng));
    // Sprinkle plausible starts so that some lines get past the first checks.
    for (std::size_t i = 0; i < junk.size(); i += 97) junk.replace(i, 6, round % 2 ? "\n$GPGG" : "\n$GNRMC");
    const NmeaLog log = parseNmea(junk);
    const NmeaStats& s = log.stats;
    EXPECT_GT(s.lines, 100u);
    EXPECT_EQ(s.used + s.time_backwards, 0u) << "a random line passed an 8-bit checksum and all field checks";
    EXPECT_EQ(s.lines, s.other_sentences + s.bad_checksum + s.missing_checksum + s.malformed + s.truncated);
    EXPECT_TRUE(log.fixes.empty());
    EXPECT_EQ(log.issues.size(), 20u);
  }
}

TEST(NmeaGarbage, CorruptedRealLogLosesOnlyTheCorruptedLines) {
  const std::string clean = nmeaFile("nmea_car_ublox8_navilock_nl8002u.log");
  const NmeaLog reference = parseNmea(clean);
  std::map<std::int64_t, core::GpsFix> truth;
  for (const core::GpsFix& f : reference.fixes) truth[microseconds(f.utc_s)] = f;

  std::mt19937 rng(7);
  std::vector<std::string> all = splitLines(clean);
  for (int round = 0; round < 30; ++round) {
    std::vector<std::string> mutated = all;
    std::set<std::size_t> hit;
    for (int k = 0; k < 15; ++k) {
      const std::size_t n = std::uniform_int_distribution<std::size_t>(0, mutated.size() - 1)(rng);
      std::string& line = mutated[n];
      const std::size_t star = line.find('*');
      if (line.empty() || line[0] != '$' || star == std::string::npos || star < 2 || hit.count(n)) continue;
      // A byte between '$' and '*' replaced or deleted: an XOR checksum always notices.
      const std::size_t at = std::uniform_int_distribution<std::size_t>(1, star - 1)(rng);
      if (rng() % 2) {
        line.erase(at, 1);
      } else {
        char c = line[at];
        while (c == line[at] || c == '\n' || c == '\r') c = static_cast<char>(rng() % 256);
        line[at] = c;
      }
      hit.insert(n);
    }
    std::string text;
    for (const std::string& l : mutated) text += l + "\n";
    const NmeaLog log = parseNmea(text);
    EXPECT_EQ(log.stats.lines, reference.stats.lines);
    EXPECT_EQ(log.stats.rejected(), hit.size());
    EXPECT_EQ(log.stats.used + log.stats.other_sentences + log.stats.rejected(), log.stats.lines);
    for (const NmeaIssue& issue : log.issues)
      EXPECT_TRUE(hit.count(issue.line - 1)) << issue.line << ": " << issue.what;
    for (const core::GpsFix& f : log.fixes) {
      const auto it = truth.find(microseconds(f.utc_s));
      ASSERT_NE(it, truth.end());
      EXPECT_EQ(f.has_position, it->second.has_position);
      EXPECT_EQ(f.lat_deg, it->second.lat_deg);
      EXPECT_EQ(f.lon_deg, it->second.lon_deg);
      if (!std::isnan(f.speed_mps)) {
        EXPECT_EQ(f.speed_mps, it->second.speed_mps);
      }
    }
  }
}

// ---- plausibility (issue 14) -------------------------------------------------------------

/// One epoch of a flight due north: GGA and RMC.
struct FlightEpoch {
  double speed_mps = 12.0;
  double north_m = 0.0;
};

/// `n` epochs at 5 Hz from 10:00:00 flying north at 12 m/s, each given to `edit` first.
std::string flight(int n, const std::function<void(int, FlightEpoch&)>& edit = {}) {
  std::string out;
  for (int i = 0; i < n; ++i) {
    FlightEpoch e;
    e.north_m = 12.0 * 0.2 * i;
    if (edit) edit(i, e);
    char tod[16], lat[16], body[160];
    std::snprintf(tod, sizeof tod, "1000%05.2f", 0.2 * i);
    std::snprintf(lat, sizeof lat, "48%07.4f", 7.0 + e.north_m / 1852.0);
    std::snprintf(body, sizeof body, "$GPGGA,%s,%s,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,", tod, lat);
    out += withChecksum(body) + "\n";
    std::snprintf(body, sizeof body, "$GPRMC,%s,A,%s,N,01131.000,E,%.2f,0.0,010120", tod, lat,
                  e.speed_mps / (1852.0 / 3600.0));
    out += withChecksum(body) + "\n";
  }
  return out;
}

struct PlausibilityCase {
  const char* name;
  std::function<void(int, FlightEpoch&)> edit;  ///< applied to epoch 10 of 20
  std::optional<Implausible> rejected;          ///< for what epoch 10 is rejected, if it is
};

void PrintTo(const PlausibilityCase& c, std::ostream* os) { *os << c.name; }

class NmeaPlausibility : public ::testing::TestWithParam<PlausibilityCase> {};

TEST_P(NmeaPlausibility, AnEpochNoSmallFixedWingCanFlyIsRejectedAndNamed) {
  const PlausibilityCase& c = GetParam();
  const NmeaLog log = parseNmea(flight(20, [&](int i, FlightEpoch& e) {
    if (i == 10) c.edit(i, e);
  }));
  EXPECT_EQ(log.stats.rejected(), 0u);
  if (!c.rejected) {
    EXPECT_EQ(log.fixes.size(), 20u);
    EXPECT_EQ(log.stats.implausible, 0u);
    return;
  }
  // Only the bad epoch goes: the ones after it are judged against the last good one.
  EXPECT_EQ(log.fixes.size(), 19u);
  EXPECT_EQ(log.stats.implausible, 1u);
  EXPECT_EQ(log.stats.used, 38u);
  for (std::size_t k = 0; k < kImplausibleKinds; ++k) {
    const ImplausibleEpochs& e = log.implausible[k];
    if (static_cast<Implausible>(k) != *c.rejected) {
      EXPECT_EQ(e.count, 0u);
      continue;
    }
    EXPECT_EQ(e.count, 1u);
    EXPECT_EQ(e.first.line, 21u) << "epoch 10's GGA";
    EXPECT_FALSE(e.first.what.empty());
  }
}

// Bounds 60 m/s, 15 m/s2 and a 20 m margin on 60 m/s x 0.2 s = 12 m, both sides of each.
INSTANTIATE_TEST_SUITE_P(
    Bounds, NmeaPlausibility,
    ::testing::Values(
        PlausibilityCase{"steady", [](int, FlightEpoch&) {}, std::nullopt},
        PlausibilityCase{"speed_1000x", [](int, FlightEpoch& e) { e.speed_mps *= 1000.0; }, Implausible::speed},
        PlausibilityCase{"speed_61", [](int, FlightEpoch& e) { e.speed_mps = 61.0; }, Implausible::speed},
        PlausibilityCase{"accel_14", [](int, FlightEpoch& e) { e.speed_mps += 14.0 * 0.2; }, std::nullopt},
        PlausibilityCase{"accel_16", [](int, FlightEpoch& e) { e.speed_mps += 16.0 * 0.2; }, Implausible::acceleration},
        PlausibilityCase{"decel_16", [](int, FlightEpoch& e) { e.speed_mps -= 16.0 * 0.2; }, Implausible::acceleration},
        PlausibilityCase{"jump_25m", [](int, FlightEpoch& e) { e.north_m += 25.0; }, std::nullopt},
        PlausibilityCase{"jump_40m", [](int, FlightEpoch& e) { e.north_m += 40.0; }, Implausible::position_jump},
        PlausibilityCase{"jump_back_40m", [](int, FlightEpoch& e) { e.north_m -= 40.0; }, Implausible::position_jump}),
    [](const ::testing::TestParamInfo<PlausibilityCase>& p) { return std::string(p.param.name); });

TEST(NmeaPlausibilityLog, EveryAbsurdEpochIsCountedUnderTheFirstOnesLine) {
  const NmeaLog log = parseNmea(flight(20, [](int, FlightEpoch& e) { e.speed_mps *= 1000.0; }));
  EXPECT_TRUE(log.fixes.empty());
  EXPECT_EQ(log.stats.implausible, 20u);
  EXPECT_EQ(log.stats.used, 0u);
  const ImplausibleEpochs& e = log.rejectedFor(Implausible::speed);
  EXPECT_EQ(e.count, 20u);
  EXPECT_EQ(e.first.line, 1u);
  EXPECT_NE(e.first.what.find("speed 12000.0 m/s above 60.0 m/s"), std::string::npos) << e.first.what;
}

TEST(NmeaPlausibilityLog, ABadFirstEpochDoesNotRejectTheFlightForLong) {
  // The first epoch says 29 m/s, the rest 12: the others differ from it by 17 m/s, which 15 m/s2
  // allows 1.13 s after it. Epochs from 1.2 s on are accepted; the bad one stays in.
  const NmeaLog log = parseNmea(flight(20, [](int i, FlightEpoch& e) {
    if (i == 0) e.speed_mps = 29.0;
  }));
  EXPECT_EQ(log.rejectedFor(Implausible::acceleration).count, 5u);  // 0.2 ... 1.0 s
  ASSERT_EQ(log.fixes.size(), 15u);
  EXPECT_EQ(microseconds(log.fixes[1].utc_s) - microseconds(log.fixes[0].utc_s), 1'200'000);
}

TEST(NmeaPlausibilityLog, BoundsAreParameters) {
  NmeaParams params;
  params.plausibility.max_speed_mps = 10.0;
  const NmeaLog log = parseNmea(flight(20), params);
  EXPECT_EQ(log.rejectedFor(Implausible::speed).count, 20u);
}

// ---- dates of a log without RMC (issue 14) -----------------------------------------------

const std::string kGga = ",4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,";

TEST(NmeaDates, ZdaDatesAGgaOnlyLog) {
  const NmeaLog log = parseNmea(lines({
      "$GPZDA,235959.00,31,12,2019,00,00",  // before any epoch: dates the next one
      "$GPGGA,235959.50" + kGga,
      "$GPGGA,000000.50" + kGga,  // past midnight: the next day
  }));
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_EQ(log.dated_by, DateSource::sentences);
  EXPECT_EQ(microseconds(log.fixes[0].utc_s), microseconds(utcOf(2019, 12, 31, 23, 59, 59.5)));
  EXPECT_EQ(microseconds(log.fixes[1].utc_s), microseconds(utcOf(2020, 1, 1, 0, 0, 0.5)));
  // A ZDA after its epoch dates that epoch and those before it.
  const NmeaLog after = parseNmea(lines({
      "$GPGGA,100000" + kGga,
      "$GPGGA,100001" + kGga,
      "$GNZDA,100001.00,11,07,2020,,",
  }));
  ASSERT_EQ(after.fixes.size(), 2u);
  EXPECT_EQ(microseconds(after.fixes[0].utc_s), microseconds(utcOf(2020, 7, 11, 10, 0, 0)));
}

TEST(NmeaDates, BadZdaIsMalformed) {
  for (const char* body : {"$GPZDA,100000.00,32,07,2020,00,00", "$GPZDA,100000.00,11,13,2020,00,00",
                           "$GPZDA,100000.00,11,07,20,00,00", "$GPZDA,100000.00,11,x7,2020,00,00"}) {
    SCOPED_TRACE(body);
    const NmeaLog log = parseNmea(lines({body, "$GPGGA,100000" + kGga}));
    EXPECT_EQ(log.stats.malformed, 1u);
    ASSERT_EQ(log.issues.size(), 1u);
    EXPECT_EQ(log.issues[0].line, 1u);
    EXPECT_EQ(log.dated_by, DateSource::none);
  }
}

struct FramesDayCase {
  const char* name;
  double frames_utc_s;
  const char* fix_time;   ///< the GGA's time of day
  double expected_utc_s;  ///< its fix's
};

void PrintTo(const FramesDayCase& c, std::ostream* os) { *os << c.name; }

class NmeaFramesDay : public ::testing::TestWithParam<FramesDayCase> {};

TEST_P(NmeaFramesDay, AGgaOnlyLogTakesTheFramesDay) {
  const FramesDayCase& c = GetParam();
  NmeaParams params;
  params.frames_utc_s = c.frames_utc_s;
  const std::string t(c.fix_time);
  const NmeaLog log = parseNmea(lines({"$GPGGA," + t + kGga}), params);
  ASSERT_EQ(log.fixes.size(), 1u);
  EXPECT_EQ(log.dated_by, DateSource::frames);
  EXPECT_EQ(microseconds(log.fixes[0].utc_s), microseconds(c.expected_utc_s));
}

INSTANTIATE_TEST_SUITE_P(Days, NmeaFramesDay,
                         ::testing::Values(FramesDayCase{"same_day", utcOf(2026, 12, 24, 10, 0, 30), "100000",
                                                         utcOf(2026, 12, 24, 10, 0, 0)},
                                           FramesDayCase{"frames_after_midnight", utcOf(2026, 12, 25, 0, 0, 2),
                                                         "235959.5", utcOf(2026, 12, 24, 23, 59, 59.5)},
                                           FramesDayCase{"frames_before_midnight", utcOf(2026, 12, 24, 23, 59, 58),
                                                         "000001", utcOf(2026, 12, 25, 0, 0, 1)},
                                           // Half a day off is still the nearest day: the overlap check says the rest.
                                           FramesDayCase{"hours_apart", utcOf(2026, 12, 24, 1, 0, 0), "120000",
                                                         utcOf(2026, 12, 24, 12, 0, 0)}),
                         [](const ::testing::TestParamInfo<FramesDayCase>& p) { return std::string(p.param.name); });

TEST(NmeaDates, FramesDayFollowsMidnightAndNeverOverridesALogDate) {
  NmeaParams params;
  params.frames_utc_s = utcOf(2026, 12, 24, 23, 59, 59);
  const NmeaLog log = parseNmea(lines({"$GPGGA,235959" + kGga, "$GPGGA,000000" + kGga}), params);
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_EQ(microseconds(log.fixes[1].utc_s), microseconds(utcOf(2026, 12, 25, 0, 0, 0)));
  const NmeaLog dated =
      parseNmea(lines({"$GPGGA,100000" + kGga, "$GPRMC,100000,A,4807.038,N,01131.000,E,1.0,45.0,010120"}), params);
  ASSERT_EQ(dated.fixes.size(), 1u);
  EXPECT_EQ(dated.dated_by, DateSource::sentences);
  EXPECT_EQ(microseconds(dated.fixes[0].utc_s), microseconds(utcOf(2020, 1, 1, 10, 0, 0)));
  const NmeaLog none = parseNmea(lines({"$GPGGA,100000" + kGga}));
  EXPECT_EQ(none.dated_by, DateSource::none);
  EXPECT_EQ(microseconds(none.fixes[0].utc_s), microseconds(utcOf(1970, 1, 1, 10, 0, 0)));
}

// ---- GLL ----------------------------------------------------------------------------------

TEST(NmeaGll, AGllOnlyReceiverGivesFixesWithItsVtgSpeed) {
  const NmeaLog log = parseNmea(lines({
      "$GPZDA,100000.00,11,07,2020,00,00",
      "$GPGLL,4807.038,N,01131.000,E,100000.00,A,A",
      "$GPVTG,45.0,T,,M,10.0,N,18.5,K,A",
      "$GPGLL,4807.040,S,01131.002,W,100001.00,A,D",
      "$GPGLL,4807.042,N,01131.004,E,100002.00,V,N",  // no fix: the epoch has no position
      "$GPGLL,4807.044,N,01131.006,E",               // NMEA 1.x: no time, joins 10:00:02
  }), decodeOnly());
  ASSERT_EQ(log.fixes.size(), 3u);
  EXPECT_EQ(log.stats.used, 6u);
  EXPECT_EQ(microseconds(log.fixes[0].utc_s), microseconds(utcOf(2020, 7, 11, 10, 0, 0)));
  EXPECT_TRUE(log.fixes[0].has_position);
  EXPECT_DOUBLE_EQ(log.fixes[0].lat_deg, 48.0 + 7.038 / 60.0);
  EXPECT_DOUBLE_EQ(log.fixes[0].lon_deg, 11.0 + 31.0 / 60.0);
  EXPECT_DOUBLE_EQ(log.fixes[0].speed_mps, 18.5 / 3.6);
  EXPECT_DOUBLE_EQ(log.fixes[1].lat_deg, -(48.0 + 7.040 / 60.0));
  EXPECT_DOUBLE_EQ(log.fixes[1].lon_deg, -(11.0 + 31.002 / 60.0));
  EXPECT_TRUE(log.fixes[2].has_position) << "the legacy GLL gives 10:00:02 its position";
  EXPECT_DOUBLE_EQ(log.fixes[2].lat_deg, 48.0 + 7.044 / 60.0);
}

TEST(NmeaGll, GgaThenRmcThenGllGiveThePosition) {
  const NmeaLog log = parseNmea(lines({
      "$GPGLL,4807.001,N,01131.000,E,100000,A,A",
      "$GPRMC,100000,A,4807.002,N,01131.000,E,10.0,45.0,010120",
      "$GPGGA,100000,4807.003,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,",
      "$GPGLL,4807.004,N,01131.000,E,100000,A,A",
      "$GPRMC,100001,A,4807.005,N,01131.000,E,10.0,45.0,010120",
      "$GPGLL,4807.006,N,01131.000,E,100001,A,A",
      "$GPGLL,4807.007,N,01131.000,E,100002,A,A",  // another time beside GGA/RMC: not an epoch
  }), decodeOnly());
  ASSERT_EQ(log.fixes.size(), 2u);
  EXPECT_DOUBLE_EQ(log.fixes[0].lat_deg, 48.0 + 7.003 / 60.0);
  EXPECT_DOUBLE_EQ(log.fixes[1].lat_deg, 48.0 + 7.005 / 60.0);
  EXPECT_EQ(log.stats.used, 7u);
}

TEST(NmeaGll, BadGllIsMalformed) {
  for (const char* body : {"$GPGLL,4807.038,X,01131.000,E,100000,A,A", "$GPGLL,4807.038,N,01131.000,E,100000,Q,A",
                           "$GPGLL,4807.038,N,01131.000,E,1000xx,A,A", "$GPGLL,4807.038,N,01131.000,E,100000,A,Z"}) {
    SCOPED_TRACE(body);
    const NmeaLog log = parseNmea(lines({body}));
    EXPECT_EQ(log.stats.malformed, 1u);
    EXPECT_TRUE(log.fixes.empty());
  }
}

}  // namespace
}  // namespace monoalt::gps
