// Telemetry CSV formatting and writing (SPEC section 8) and the tolerant truth.csv reader.
#include <gtest/gtest.h>

#include "support/process.hpp"
#include "support/test_data.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>

#include "monoalt/runtime/telemetry.hpp"
#include "monoalt/runtime/truth.hpp"

namespace monoalt::runtime {
namespace {

namespace fs = std::filesystem;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Scratch directory under the build tree, one per test.
fs::path scratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return test::scratchDir("runtime_telemetry/" + std::string(info->test_suite_name()) + "." + info->name());
}

std::string writeText(const fs::path& path, const std::string& text) { return test::writeFile(path.string(), text); }

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::size_t columnCount(const std::string& row) {
  return static_cast<std::size_t>(std::count(row.begin(), row.end(), ',')) + 1;
}

// ---------------------------------------------------------------------------------------------
// formatValue

TEST(FormatValue, FixedDecimals) {
  EXPECT_EQ(formatValue(1.0, 3), "1.000");
  EXPECT_EQ(formatValue(29.98765, 3), "29.988");
  EXPECT_EQ(formatValue(-1.25, 1), "-1.2");  // printf rounding (half to even on the binary value)
  EXPECT_EQ(formatValue(-2.5, 4), "-2.5000");
  EXPECT_EQ(formatValue(12345.678901, 6), "12345.678901");
  EXPECT_EQ(formatValue(7.6, 0), "8");
}

TEST(FormatValue, NanAndInfinityPrintNan) {
  EXPECT_EQ(formatValue(kNaN, 3), "nan");
  EXPECT_EQ(formatValue(-kNaN, 3), "nan");
  EXPECT_EQ(formatValue(kInf, 3), "nan");
  EXPECT_EQ(formatValue(-kInf, 6), "nan");
}

TEST(FormatValue, NegativeZeroPrintsAsZero) {
  EXPECT_EQ(formatValue(-0.0, 3), "0.000");
  EXPECT_EQ(formatValue(-0.0001, 3), "0.000");  // rounds to zero
  EXPECT_EQ(formatValue(-0.0004999, 3), "0.000");
  EXPECT_EQ(formatValue(-0.0, 0), "0");
  EXPECT_EQ(formatValue(0.0, 3), "0.000");
  EXPECT_EQ(formatValue(-0.0006, 3), "-0.001");  // a real negative keeps its sign
  EXPECT_EQ(formatValue(-10.0, 2), "-10.00");
}

TEST(FormatValue, LargeValuesDoNotTruncate) {
  EXPECT_EQ(formatValue(1e20, 3), "100000000000000000000.000");
  EXPECT_EQ(formatValue(-1e20, 0), "-100000000000000000000");
}

// ---------------------------------------------------------------------------------------------
// Headers and rows

TEST(TelemetryHeaders, StartWithTheSpecTextExtrasAfter) {
  const std::string spec_altitude =
      "frame,utc,valid,direction_deg,feature_blocks,trusted_blocks,direction_blocks,disparity_px,"
      "speed_mps,baseline_m,altitude_raw_m,altitude_m";
  EXPECT_EQ(std::string(kAltitudeHeader), spec_altitude + ",roll_rate_deg_s,pitch_rate_deg_s,yaw_rate_deg_s,height_m,attitude,yaw_source");
  EXPECT_EQ(std::string(kControlHeader), "utc,mode,delta_h_m,pitch_v,roll_v,height_used");
  EXPECT_STREQ(kSkylineHeader, "frame,utc,valid,roll_deg,horizon_offset_px,confidence,reason");
  EXPECT_EQ(columnCount(kAltitudeHeader), 18u);
  EXPECT_EQ(columnCount(kControlHeader), 6u);
}

TEST(AltitudeRow, ValidSampleHasTheColumnsInHeaderOrder) {
  altitude::AltitudeSample s;
  s.utc_s = 45296.123456;
  s.valid = true;
  s.direction_deg = 12.3456;
  s.feature_blocks = 150;
  s.trusted_blocks = 120;
  s.direction_blocks = 90;
  s.disparity_px = 5.12345;
  s.speed_mps = 14.5;
  s.baseline_m = 0.483333;
  s.altitude_raw_m = 30.1234;
  s.altitude_m = 29.9876;
  s.reason = "not written";
  const std::string row = altitudeRow(7, s);
  EXPECT_EQ(columnCount(row), 18u) << row;
  EXPECT_EQ(row, "7,45296.123456,1,12.346,150,120,90,5.1235,14.5000,0.48333,30.123,29.988,nan,nan,nan,nan,0,none");
  s.roll_rate_deg_s = 4.79486;
  s.pitch_rate_deg_s = -0.9382;
  s.yaw_rate_deg_s = 0.04;
  s.height_m = 29.9012;
  s.attitude_known = true;
  s.yaw_source = "fused";
  EXPECT_EQ(altitudeRow(7, s), row.substr(0, row.size() - 23) + ",4.7949,-0.9382,0.0400,29.901,1,fused");
}

TEST(AltitudeRow, InvalidSampleWritesZeroAndNan) {
  altitude::AltitudeSample s;  // defaults: NaN everywhere, valid false, counts 0
  s.utc_s = 100.0;
  s.reason = "no pair, with, commas";  // reason is not a column
  const std::string row = altitudeRow(0, s);
  EXPECT_EQ(columnCount(row), 18u) << row;
  EXPECT_EQ(row, "0,100.000000,0,nan,0,0,0,nan,nan,nan,nan,nan,nan,nan,nan,nan,0,none");
}

TEST(AltitudeRow, NegativeZeroDirectionPrintsZero) {
  altitude::AltitudeSample s;
  s.utc_s = 0.0;
  s.direction_deg = -0.0;
  const std::string row = altitudeRow(1, s);
  EXPECT_EQ(row.substr(0, std::string("1,0.000000,0,0.000,").size()), "1,0.000000,0,0.000,") << row;
}

TEST(ControlRow, SpecColumnsThenTheHeightUsed) {
  control::ControlOutput c;
  c.utc_s = 45296.5;
  c.mode = control::Mode::automatic;
  c.delta_h_m = -1.23456;
  c.pitch_v = 2.75;
  c.roll_v = 2.5;
  c.pitch_failsafe = true;  // not a column
  const std::string row = controlRow(c, "vertical");
  EXPECT_EQ(columnCount(row), 6u) << row;
  EXPECT_EQ(row, "45296.500000,AUTO,-1.235,2.7500,2.5000,vertical");
}

TEST(ControlRow, ManualWithoutAltitude) {
  control::ControlOutput c;  // delta_h NaN, neutral voltages
  c.utc_s = 1.0;
  const std::string row = controlRow(c, "depth");
  EXPECT_EQ(columnCount(row), 6u) << row;
  EXPECT_EQ(row, "1.000000,MANUAL,nan," + formatValue(control::kNeutral_v, 4) + "," +
                     formatValue(control::kNeutral_v, 4) + ",depth");
}

TEST(ControlRow, NegativeZeroDeltaPrintsZero) {
  control::ControlOutput c;
  c.utc_s = 2.0;
  c.delta_h_m = -0.0;
  EXPECT_EQ(controlRow(c, "vertical").substr(0, 22), "2.000000,MANUAL,0.000,");
}

// ---------------------------------------------------------------------------------------------
// CsvFile

TEST(CsvFile, WritesHeaderAndLines) {
  const std::string path = (scratchDir() / "control.csv").string();
  {
    CsvFile f(path, kControlHeader);
    EXPECT_EQ(f.path(), path);
    // Flushed per row: readable before the file is closed.
    EXPECT_EQ(slurp(path), std::string(kControlHeader) + "\n");
    control::ControlOutput c;
    c.utc_s = 1.0;
    f.writeLine(controlRow(c, "vertical"));
    f.writeLine("x,y");
    EXPECT_EQ(slurp(path), std::string(kControlHeader) + "\n" + controlRow(c, "vertical") + "\nx,y\n");
  }
  control::ControlOutput c;
  c.utc_s = 1.0;
  EXPECT_EQ(slurp(path), std::string(kControlHeader) + "\n" + controlRow(c, "vertical") + "\nx,y\n");
}

TEST(CsvFile, TruncatesAnExistingFile) {
  const fs::path dir = scratchDir();
  const std::string path = writeText(dir / "a.csv", "old contents\nmore\n");
  { CsvFile f(path, "h"); }
  EXPECT_EQ(slurp(path), "h\n");
}

TEST(CsvFile, MissingDirectoryThrowsNamingPath) {
  const std::string path = (scratchDir() / "no_such_dir" / "altitude.csv").string();
  try {
    CsvFile f(path, kAltitudeHeader);
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(CsvFile, WriteFailureThrowsNamingPath) {
  if (!fs::exists("/dev/full")) GTEST_SKIP() << "no /dev/full";
  try {
    CsvFile f("/dev/full", "h");
    f.writeLine("1,2,3");
    FAIL() << "expected an exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/full"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------------------------------------
// readTruthCsv

TEST(TruthCsv, ReadsSpecColumns) {
  const std::string path =
      writeText(scratchDir() / "truth.csv",
                "frame,utc,altitude_true_m,speed_true_mps,direction_true_deg,disparity_true_px\n"
                "0,100.000000,nan,15.0,nan,nan\n"
                "1,100.033367,30.5,15.1,2.5,6.25\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_TRUE(warning.empty()) << warning;
  EXPECT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->columns.size(), 6u);
  EXPECT_TRUE(std::isnan(t->get(0, "altitude_true_m")));
  EXPECT_TRUE(std::isnan(t->get(0, "disparity_true_px")));
  EXPECT_DOUBLE_EQ(t->get(0, "speed_true_mps"), 15.0);
  EXPECT_DOUBLE_EQ(t->get(1, "altitude_true_m"), 30.5);
  EXPECT_DOUBLE_EQ(t->get(1, "utc"), 100.033367);
  EXPECT_DOUBLE_EQ(t->get(1, "disparity_true_px"), 6.25);
}

TEST(TruthCsv, ColumnsByNameInAnyOrderExtrasIgnored) {
  const std::string path = writeText(scratchDir() / "truth.csv",
                                     "notes_code,altitude_true_m,utc,frame,extra\n"
                                     "9,31.5,200.5,3,1e3\n"
                                     "8,32.25,200.6,4,-1\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_TRUE(warning.empty()) << warning;
  EXPECT_DOUBLE_EQ(t->get(3, "altitude_true_m"), 31.5);
  EXPECT_DOUBLE_EQ(t->get(4, "altitude_true_m"), 32.25);
  EXPECT_DOUBLE_EQ(t->get(4, "utc"), 200.6);
  EXPECT_TRUE(std::isnan(t->get(3, "speed_true_mps")));  // absent column
  EXPECT_TRUE(std::isnan(t->get(5, "altitude_true_m")));  // absent frame
}

TEST(TruthCsv, ForwardTruthAndCrlf) {
  const std::string path = writeText(scratchDir() / "forward_truth.csv",
                                     "frame,utc,roll_true_deg,horizon_offset_true_px\r\n"
                                     "0,1.0,-3.5,nan\r\n"
                                     "1,1.1,-3.25,12\r\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_DOUBLE_EQ(t->get(0, "roll_true_deg"), -3.5);
  EXPECT_TRUE(std::isnan(t->get(0, "horizon_offset_true_px")));
  EXPECT_DOUBLE_EQ(t->get(1, "horizon_offset_true_px"), 12.0);
}

TEST(TruthCsv, WrongColumnCountIsWarningNamingFile) {
  const std::string path = writeText(scratchDir() / "truth.csv",
                                     "frame,utc,altitude_true_m\n"
                                     "0,1.0,nan\n"
                                     "1,1.1\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  EXPECT_FALSE(t.has_value());
  EXPECT_NE(warning.find(path), std::string::npos) << warning;
  EXPECT_NE(warning.find(path + ":3:"), std::string::npos) << warning;
  EXPECT_EQ(warning.find('\n'), std::string::npos) << warning;
}

TEST(TruthCsv, TooManyColumnsIsWarning) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,utc\n0,1.0,2.0\n");
  std::string warning;
  EXPECT_FALSE(readTruthCsv(path, warning).has_value());
  EXPECT_NE(warning.find(path), std::string::npos) << warning;
}

TEST(TruthCsv, NoFrameColumnIsWarning) {
  const std::string path = writeText(scratchDir() / "truth.csv", "utc,altitude_true_m\n1.0,30\n");
  std::string warning;
  EXPECT_FALSE(readTruthCsv(path, warning).has_value());
  EXPECT_NE(warning.find(path), std::string::npos) << warning;
  EXPECT_NE(warning.find("frame"), std::string::npos) << warning;
}

TEST(TruthCsv, BadFrameNumberIsWarning) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,utc\nx,1.0\n");
  std::string warning;
  EXPECT_FALSE(readTruthCsv(path, warning).has_value());
  EXPECT_NE(warning.find(path + ":2:"), std::string::npos) << warning;
}

TEST(TruthCsv, EmptyFileIsWarning) {
  const std::string path = writeText(scratchDir() / "truth.csv", "");
  std::string warning;
  EXPECT_FALSE(readTruthCsv(path, warning).has_value());
  EXPECT_NE(warning.find(path), std::string::npos) << warning;
}

TEST(TruthCsv, MissingFileIsNotFatal) {
  // Real flights have no truth.csv; replay passes the path unconditionally, so this is silent.
  std::string warning;
  EXPECT_FALSE(readTruthCsv((scratchDir() / "truth.csv").string(), warning).has_value());
  EXPECT_TRUE(warning.empty()) << warning;
}

TEST(TruthCsv, UnreadableFileIsWarningNamingFile) {
  // There but unreadable (here a directory) is a problem worth a warning, not a flight without truth.
  const fs::path path = scratchDir() / "truth.csv";
  fs::create_directories(path);
  std::string warning;
  EXPECT_FALSE(readTruthCsv(path.string(), warning).has_value());
  EXPECT_EQ(warning, path.string() + ": cannot read truth file, truth ignored");
}

TEST(TruthCsv, HeaderOnlyGivesEmptyTable) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,utc\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_TRUE(t->rows.empty());
}

TEST(TruthCsv, BlankLinesSkipped) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,utc\n0,1.0\n\n1,1.5\n\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_DOUBLE_EQ(t->get(1, "utc"), 1.5);
}

// BUG: with CRLF line endings a trailing blank line ("\r\n") is not skipped: it splits to one
// empty cell and the whole truth file is discarded as "wrong column count".
TEST(TruthCsv, CrlfTrailingBlankLineSkipped) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,utc\r\n0,1.0\r\n\r\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_DOUBLE_EQ(t->get(0, "utc"), 1.0);
}

// BUG: an empty cell (a value that does not exist) is read as 0.0 by strtod, not NaN, so a
// missing truth altitude becomes a 0 m truth in the summary error statistics.
TEST(TruthCsv, EmptyCellReadsAsNanNotZero) {
  const std::string path = writeText(scratchDir() / "truth.csv", "frame,altitude_true_m,utc\n0,,1.0\n");
  std::string warning;
  const auto t = readTruthCsv(path, warning);
  ASSERT_TRUE(t.has_value()) << warning;
  EXPECT_TRUE(std::isnan(t->get(0, "altitude_true_m"))) << t->get(0, "altitude_true_m");
}

}  // namespace
}  // namespace monoalt::runtime
