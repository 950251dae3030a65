// GPS input that cannot fool replay (issue 14): a simulated flight replayed with its NMEA log
// damaged the ways real logs are (absurd speeds), with valid checksums throughout.
#include <gtest/gtest.h>

#include <cstdio>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

/// The comma-separated fields of a sentence without its checksum.
std::vector<std::string> fieldsOf(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream in(line.substr(0, line.find('*')));
  for (std::string f; std::getline(in, f, ',');) out.push_back(f);
  if (!line.empty() && line[line.find('*') - 1] == ',') out.emplace_back();
  return out;
}

std::string joined(const std::vector<std::string>& fields) {
  std::string out;
  for (std::size_t i = 0; i < fields.size(); ++i) out += (i ? "," : "") + fields[i];
  return out;
}

/// The log with each sentence's fields passed through `edit` (false drops the sentence) and its
/// checksum recomputed, CRLF as the simulator writes it.
std::string rewriteLog(const std::string& text, const std::function<bool(std::vector<std::string>&)>& edit) {
  std::string out;
  for (const std::string& line : splitLines(text)) {
    if (line.empty()) continue;
    std::vector<std::string> f = fieldsOf(line);
    if (!edit(f)) continue;
    out += gps::withChecksum(joined(f)) + "\r\n";
  }
  return out;
}

std::string scaled(const std::string& number, double factor) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", std::stod(number) * factor);
  return buf;
}

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

class GpsInput : public ::testing::Test {
protected:
  // Per test: ctest runs each test in its own process, in parallel.
  void SetUp() override {
    dir_ = scratchDir(std::string("gps_input_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    bundle_ = dir_ + "/flight";
    const CommandResult r =
        runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") + "' --out '" +
                   bundle_ + "' --duration 1 --altitude 30 --speed 12");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  void rewrite(const std::function<bool(std::vector<std::string>&)>& edit) {
    const std::string path = bundle_ + "/gps.nmea";
    writeFile(path, rewriteLog(readFile(path), edit));
  }
  CommandResult replay() { return runMonoalt("replay --quiet '" + bundle_ + "' --out '" + dir_ + "/out'"); }
  std::size_t validPairs() {
    const auto alt = readCsvColumns(dir_ + "/out/altitude.csv");
    std::size_t n = 0;
    for (const double v : alt.at("valid")) n += v == 1.0 ? 1 : 0;
    return n;
  }
  std::string dir_, bundle_;
};

TEST_F(GpsInput, TheUntouchedLogGivesAltitudes) {
  const CommandResult r = replay();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GT(validPairs(), 25U) << r.output;
  EXPECT_EQ(r.output.find("implausible"), std::string::npos) << r.output;
}

TEST_F(GpsInput, SpeedsAThousandTimesTooLargeGiveNoAltitudeAndOneWarning) {
  std::size_t speeds = 0;
  rewrite([&](std::vector<std::string>& f) {
    if (f[0] == "$GPRMC" && !f[7].empty()) {
      f[7] = scaled(f[7], 1000.0);
      ++speeds;
    }
    if (f[0] == "$GPVTG") {
      f[5] = scaled(f[5], 1000.0);
      f[7] = scaled(f[7], 1000.0);
    }
    return true;
  });
  ASSERT_GT(speeds, 10U);
  const CommandResult r = replay();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(validPairs(), 0U) << r.output;
  // One warning for the kind, naming the log's first bad line and how many epochs went, not one
  // line per epoch.
  EXPECT_EQ(countOf(r.output, "implausible speed"), 1U) << r.output;
  EXPECT_NE(r.output.find("gps.nmea:1: speed "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(std::to_string(speeds) + " GPS epochs rejected as implausible speed"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("gps.max_speed_mps"), std::string::npos) << r.output;
}

TEST_F(GpsInput, AnAltitudeOutsideTheConfiguredRangeIsNeverValid) {
  // Speeds 50 times too large let through (bounds raised, the receiver's speed used alone):
  // eq. 3 then reads 1.5 km, which down.max_altitude_m (1000 m) does not believe.
  rewrite([&](std::vector<std::string>& f) {
    if (f[0] == "$GPRMC" && !f[7].empty()) f[7] = scaled(f[7], 50.0);
    if (f[0] == "$GPVTG") {
      f[5] = scaled(f[5], 50.0);
      f[7] = scaled(f[7], 50.0);
    }
    return true;
  });
  const CommandResult r = runMonoalt("replay --quiet '" + bundle_ + "' --out '" + dir_ +
                                     "/out' --set gps.speed_source=receiver --set gps.max_speed_mps=1000 "
                                     "--set gps.max_accel_mps2=1000");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(validPairs(), 0U) << r.output;
  EXPECT_NE(r.output.find("pairs: altitude implausible"), std::string::npos) << r.output;
  const auto alt = readCsvColumns(dir_ + "/out/altitude.csv");
  std::size_t kilometres = 0;
  for (const double h : alt.at("altitude_raw_m")) kilometres += h > 1200.0 ? 1 : 0;
  EXPECT_GT(kilometres, 25U) << "the raw altitude is still logged";
}

TEST_F(GpsInput, AGgaOnlyLogIsDatedFromTheFramesWithAWarning) {
  std::string ddmmyy;
  rewrite([&](std::vector<std::string>& f) {
    if (f[0] == "$GPRMC" && ddmmyy.empty()) ddmmyy = f[9];
    return f[0] == "$GPGGA";
  });
  ASSERT_EQ(ddmmyy.size(), 6U);
  ASSERT_EQ(readFile(bundle_ + "/gps.nmea").find("RMC"), std::string::npos);
  const CommandResult r = replay();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  // The speed then comes from the positions alone, on every pair.
  EXPECT_GE(validPairs(), 28U) << r.output;
  EXPECT_EQ(r.output.find("stale"), std::string::npos) << r.output;
  EXPECT_EQ(countOf(r.output, "no date in the log"), 1U) << r.output;
  const std::string iso = "20" + ddmmyy.substr(4, 2) + "-" + ddmmyy.substr(2, 2) + "-" + ddmmyy.substr(0, 2);
  EXPECT_NE(r.output.find("dated " + iso + " from the frames"), std::string::npos) << r.output;
}

TEST_F(GpsInput, AGgaOnlyLogWithZdaIsDatedByItsZda) {
  // Each RMC replaced by a ZDA of its time and date (as u-blox receivers and chartplotters
  // write them), VTG gone: no speed from the receiver, no warning about the date.
  rewrite([](std::vector<std::string>& f) {
    if (f[0] == "$GPRMC") {
      const std::string date = f[9];
      f = {"$GPZDA", f[1], date.substr(0, 2), date.substr(2, 2), "20" + date.substr(4, 2), "00", "00"};
    }
    return f[0] != "$GPVTG";
  });
  const CommandResult r = replay();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_GE(validPairs(), 28U) << r.output;
  EXPECT_EQ(r.output.find("no date in the log"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(" 0 rejected\n"), std::string::npos) << "every ZDA decoded:\n" << r.output;
}

TEST_F(GpsInput, ALogADayOffTheVideoSaysSoInOneLine) {
  // Every RMC dated a day later: fixes and frames no longer meet.
  rewrite([](std::vector<std::string>& f) {
    if (f[0] == "$GPRMC") {
      const std::string& d = f[9];
      const core::CivilDate next = core::civilFromDays(
          core::daysFromCivil(2000 + std::stoi(d.substr(4, 2)), static_cast<unsigned>(std::stoi(d.substr(2, 2))),
                              static_cast<unsigned>(std::stoi(d.substr(0, 2)))) +
          1);
      char buf[8];
      std::snprintf(buf, sizeof buf, "%02u%02u%02d", next.day, next.month, static_cast<int>(next.year % 100));
      f[9] = buf;
    }
    return true;
  });
  const CommandResult r = replay();
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(validPairs(), 0U) << r.output;
  const auto frames = readCsvColumns(bundle_ + "/down.csv").at("utc");
  ASSERT_FALSE(frames.empty());
  std::size_t lines = 0;
  for (const std::string& line : splitLines(r.output)) {
    if (line.find("do not overlap in time") == std::string::npos) continue;
    ++lines;
    EXPECT_NE(line.find("gps.nmea: the GPS fixes (" + core::isoUtc(frames.front() + 86400.0).substr(0, 10)),
              std::string::npos)
        << line;
    EXPECT_NE(line.find("and the frames (" + core::isoUtc(frames.front()) + " to " + core::isoUtc(frames.back())),
              std::string::npos)
        << line;
  }
  EXPECT_EQ(lines, 1U) << r.output;
}

}  // namespace
}  // namespace monoalt::test
