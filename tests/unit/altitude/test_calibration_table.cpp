// Tests of the calibration table (SPEC section 6): interpolation, nearest baseline, CSV errors.
#include "monoalt/altitude/calibration_table.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace monoalt::altitude {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Two baselines with different, easily hand-checked maps. Baselines 0.25 and 0.5 are exact in
// binary, so the midpoint 0.375 is an exact tie.
CalibrationTable twoBaselineTable() {
  return CalibrationTable({
      // baseline 0.25: slope 10/11 up to 30 m, then 10/8.
      {0.25, 22.0, 20.0},
      {0.25, 33.0, 30.0},
      {0.25, 41.0, 40.0},
      // baseline 0.5: offset by +2 m (rows given out of order on purpose).
      {0.5, 40.0, 42.0},
      {0.5, 20.0, 22.0},
  });
}

struct ApplyRow {
  const char* name;
  double baseline_m;
  double detected_m;
  double expected_m;
};

const ApplyRow kApplyRows[] = {
    // Interpolation in the first group.
    {"node low", 0.25, 22.0, 20.0},
    {"node mid", 0.25, 33.0, 30.0},
    {"node high", 0.25, 41.0, 40.0},
    {"between first nodes", 0.25, 27.5, 25.0},   // halfway 22..33 -> 20..30
    {"between last nodes", 0.25, 37.0, 35.0},    // halfway 33..41 -> 30..40
    // Extrapolation with the end segments.
    {"below low end", 0.25, 11.0, 10.0},         // slope 10/11 from (22, 20)
    {"above high end", 0.25, 49.0, 50.0},        // slope 10/8 from (41, 40)
    // Second group, extrapolated both ways.
    {"second group inside", 0.5, 30.0, 32.0},
    {"second group below", 0.5, 10.0, 12.0},
    {"second group above", 0.5, 60.0, 62.0},
    // Nearest baseline.
    {"below all baselines -> 0.25", 0.01, 33.0, 30.0},
    {"closer to 0.25", 0.3, 33.0, 30.0},
    {"exact tie -> smaller baseline", 0.375, 33.0, 30.0},
    {"just past the tie -> 0.5", 0.376, 30.0, 32.0},
    {"above all baselines -> 0.5", 3.0, 30.0, 32.0},
};

TEST(CalibrationTable, ApplyRows) {
  const CalibrationTable table = twoBaselineTable();
  for (const auto& row : kApplyRows) {
    SCOPED_TRACE(row.name);
    EXPECT_NEAR(table.apply(row.baseline_m, row.detected_m), row.expected_m, 1e-12);
  }
}

TEST(CalibrationTable, NodesAreExact) {
  const CalibrationTable table = twoBaselineTable();
  EXPECT_EQ(table.apply(0.25, 41.0), 40.0);
  EXPECT_EQ(table.apply(0.5, 40.0), 42.0);
}

TEST(CalibrationTable, EmptyIsIdentity) {
  const CalibrationTable table;
  EXPECT_TRUE(table.empty());
  EXPECT_EQ(table.apply(0.3, 27.25), 27.25);
  EXPECT_TRUE(std::isnan(table.apply(0.3, kNaN)));
}

TEST(CalibrationTable, NaNInputGivesNaN) {
  const CalibrationTable table = twoBaselineTable();
  EXPECT_TRUE(std::isnan(table.apply(0.25, kNaN)));
  EXPECT_TRUE(std::isnan(table.apply(kNaN, 30.0)));
}

TEST(CalibrationTable, ConstructorRejectsBadRows) {
  using Rows = std::vector<CalibrationRow>;
  EXPECT_THROW(CalibrationTable(Rows{{0.2, 20.0, 20.0}}), std::invalid_argument);  // 1 row
  EXPECT_THROW(CalibrationTable(Rows{{0.2, 20.0, 20.0}, {0.2, 20.0, 21.0}}),
               std::invalid_argument);  // repeated detected
  EXPECT_THROW(CalibrationTable(Rows{{0.2, 20.0, 20.0}, {0.2, kNaN, 21.0}}),
               std::invalid_argument);
  EXPECT_THROW(CalibrationTable(Rows{{0.2, 20.0, 20.0}, {0.2, 25.0, -1.0}}),
               std::invalid_argument);
  EXPECT_THROW(CalibrationTable(Rows{{0.0, 20.0, 20.0}, {0.0, 25.0, 25.0}}),
               std::invalid_argument);
  EXPECT_NO_THROW(CalibrationTable(Rows{}));
}

TEST(CalibrationTable, ParsesCsvWithCrlfAndWhitespace) {
  const std::string text =
      "\xEF\xBB\xBF baseline_m , detected_m,actual_m \r\n"
      "0.20,20.5,20\r\n"
      "\r\n"
      "0.20, 40.9 ,40\r\n"
      "0.22,20.4,20\r\n"
      "0.22,40.7,40";  // no final newline
  const CalibrationTable table = CalibrationTable::parseCsv(text, "cal.csv");
  EXPECT_FALSE(table.empty());
  EXPECT_NEAR(table.apply(0.2, 20.5), 20.0, 1e-12);
  EXPECT_NEAR(table.apply(0.2, 30.7), 30.0, 1e-12);   // halfway 20.5..40.9
  EXPECT_NEAR(table.apply(0.22, 30.55), 30.0, 1e-12); // halfway 20.4..40.7
  EXPECT_NEAR(table.apply(0.215, 40.7), 40.0, 1e-12); // 0.215 is nearer 0.22
}

TEST(CalibrationTable, HeaderOnlyIsEmpty) {
  EXPECT_TRUE(CalibrationTable::parseCsv("baseline_m,detected_m,actual_m\n", "x.csv").empty());
}

// Every error names the source and the line ("<source>:<line>: ..."), SPEC section 11.
struct ErrorRow {
  const char* name;
  const char* text;
  const char* message_prefix;  // what the message must start with
  const char* message_part;    // and contain
};

const ErrorRow kErrorRows[] = {
    {"empty file", "", "cal.csv:1: ", "missing header"},
    {"blank lines only", "\n\n", "cal.csv:2: ", "missing header"},
    {"unknown header", "baseline,detected,actual\n0.2,20,20\n", "cal.csv:1: ", "unknown header"},
    {"header with extra column", "baseline_m,detected_m,actual_m,note\n", "cal.csv:1: ",
     "unknown header"},
    {"header reordered", "detected_m,baseline_m,actual_m\n", "cal.csv:1: ", "unknown header"},
    {"comment line is not a header", "# calibration\nbaseline_m,detected_m,actual_m\n",
     "cal.csv:1: ", "unknown header"},
    {"bad number", "baseline_m,detected_m,actual_m\n0.2,20,20\n0.2,2O.5,21\n", "cal.csv:3: ",
     "bad number '2O.5'"},
    {"trailing junk", "baseline_m,detected_m,actual_m\n0.2,20,20m\n0.2,30,30\n", "cal.csv:2: ",
     "bad number"},
    {"empty cell", "baseline_m,detected_m,actual_m\n0.2,,20\n0.2,30,30\n", "cal.csv:2: ",
     "bad number"},
    {"too few columns", "baseline_m,detected_m,actual_m\n0.2,20\n", "cal.csv:2: ", "columns"},
    {"too many columns", "baseline_m,detected_m,actual_m\n0.2,20,20,1\n", "cal.csv:2: ",
     "columns"},
    {"NaN", "baseline_m,detected_m,actual_m\n0.2,20,20\n0.2,nan,30\n", "cal.csv:3: ", "NaN"},
    {"infinite", "baseline_m,detected_m,actual_m\n0.2,inf,20\n0.2,30,30\n", "cal.csv:2: ",
     "infinite"},
    {"zero baseline", "baseline_m,detected_m,actual_m\n0,20,20\n0,30,30\n", "cal.csv:2: ",
     "positive"},
    {"negative actual", "baseline_m,detected_m,actual_m\n0.2,20,20\n0.2,30,-30\n", "cal.csv:3: ",
     "positive"},
    {"duplicate detected", "baseline_m,detected_m,actual_m\n0.2,20,20\n0.2,30,30\n0.2,20,21\n",
     "cal.csv:4: ", "duplicate detected_m 20"},
    {"group of one row",
     "baseline_m,detected_m,actual_m\n0.2,20,20\n0.2,30,30\n0.22,20,20\n", "cal.csv:4: ",
     "baseline 0.22"},
    {"CRLF line count", "baseline_m,detected_m,actual_m\r\n0.2,20,20\r\n0.2,x,30\r\n",
     "cal.csv:3: ", "bad number"},
};

TEST(CalibrationTable, CsvErrorsNameTheLine) {
  for (const auto& row : kErrorRows) {
    SCOPED_TRACE(row.name);
    try {
      (void)CalibrationTable::parseCsv(row.text, "cal.csv");
      ADD_FAILURE() << "no exception";
    } catch (const std::invalid_argument& e) {
      const std::string message = e.what();
      EXPECT_EQ(message.rfind(row.message_prefix, 0), 0u) << message;
      EXPECT_NE(message.find(row.message_part), std::string::npos) << message;
      EXPECT_EQ(message.find('\n'), std::string::npos) << "one-line message: " << message;
    }
  }
}

TEST(CalibrationTable, ToCsvRoundTrips) {
  const CalibrationTable table({
      {0.2, 20.125, 20.0},
      {0.2, 1.0 / 3.0 + 30.0, 30.1},
      {0.1 + 0.2, 25.0, 24.5},  // 0.30000000000000004: must survive exactly
      {0.1 + 0.2, 35.0, 34.25},
  });
  const std::string csv = table.toCsv();
  EXPECT_EQ(csv.rfind("baseline_m,detected_m,actual_m\n", 0), 0u);
  const CalibrationTable back = CalibrationTable::parseCsv(csv, "roundtrip");
  EXPECT_EQ(back.toCsv(), csv);
  for (double d = 10.0; d < 50.0; d += 0.7) {
    EXPECT_EQ(back.apply(0.2, d), table.apply(0.2, d));
    EXPECT_EQ(back.apply(0.1 + 0.2, d), table.apply(0.1 + 0.2, d));
  }
  // Short numbers stay short ("0.2", not "0.20000000000000001"), long ones keep every digit.
  EXPECT_NE(csv.find("\n0.2,20.125,20\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\n0.2,30.333333333333332,30.1\n"), std::string::npos) << csv;
  EXPECT_NE(csv.find("\n0.30000000000000004,25,24.5\n"), std::string::npos) << csv;
}

TEST(CalibrationTable, ExampleFileFollowsThePapersLayout) {
  const std::string path = std::string(MONOALT_DATA_DIR) + "/calibration/example_calibration.csv";
  std::ifstream file(path, std::ios::binary);
  if (!file) GTEST_SKIP() << "no example table at " << path;
  std::ostringstream text;
  text << file.rdbuf();
  const CalibrationTable table = CalibrationTable::parseCsv(text.str(), path);
  ASSERT_FALSE(table.empty());
  // Paper section 4: baselines 0.20-0.50 m every 0.02 m, targets at 20-40 m; its Figure 10
  // bounds the detected-vs-real error by 2 m, so the correction must stay that small.
  for (int i = 0; i <= 15; ++i) {
    const double b = 0.20 + 0.02 * i;
    for (double actual_m = 20.0; actual_m <= 40.0; actual_m += 2.0) {
      // Detected reads high in the example; invert the map numerically by bisection.
      double lo = 15.0, hi = 45.0;
      for (int k = 0; k < 80; ++k) {
        const double mid = 0.5 * (lo + hi);
        (table.apply(b, mid) < actual_m ? lo : hi) = mid;
      }
      EXPECT_LT(std::abs(lo - actual_m), 2.0);
      EXPECT_NEAR(table.apply(b, lo), actual_m, 1e-9);
    }
  }
}

}  // namespace
}  // namespace monoalt::altitude
