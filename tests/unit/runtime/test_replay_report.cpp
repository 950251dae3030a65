// replay's report tables: the summary's numbers and why pairs and frames were withheld.
#include <gtest/gtest.h>

#include "monoalt/runtime/replay_report.hpp"

namespace monoalt::runtime {
namespace {

std::string valueOf(const ui::ReportTable& t, const std::string& quantity) {
  for (const auto& row : t.rows) {
    if (row.at(0) == quantity) return row.at(1);
  }
  return "(no row " + quantity + ")";
}

ReplaySummary summaryWithWithheldPairs() {
  ReplaySummary s;
  s.frames = 41;
  s.pairs = 40;
  s.valid = 30;
  s.seconds = 1.3;
  s.invalid_reasons = {{"GPS speed stale", 8}, {"direction invalid", 2}};
  s.has_forward = true;
  s.forward_frames = 41;
  s.skyline_valid = 40;
  s.skyline_invalid = {{"unconfirmed", 1}};
  s.has_truth = true;
  s.altitude_raw_err_pct = {30, 0.3384, 1.1216, 5.2541};
  return s;
}

TEST(ReplayReport, WithheldTableCountsEachReasonWithItsShare) {
  const ui::ReportTable t = withheldTable(summaryWithWithheldPairs());
  EXPECT_EQ(t.id, "withheld");
  ASSERT_EQ(t.rows.size(), 3u);
  using Row = std::vector<std::string>;
  EXPECT_EQ(t.rows[0], (Row{"downward pair (no altitude)", "GPS speed stale", "8", "20.0 %"}));
  EXPECT_EQ(t.rows[1], (Row{"downward pair (no altitude)", "direction invalid", "2", "5.0 %"}));
  EXPECT_EQ(t.rows[2], (Row{"forward frame (no skyline)", "unconfirmed", "1", "2.4 %"}));

  ReplaySummary none;
  none.pairs = 10;
  none.valid = 10;
  const ui::ReportTable empty = withheldTable(none);
  EXPECT_TRUE(empty.rows.empty());
  EXPECT_EQ(empty.when_empty, "None: every pair has an altitude.");
}

TEST(ReplayReport, SummaryTableHasWhatReplayPrints) {
  const ui::ReportTable t = summaryTable(summaryWithWithheldPairs());
  EXPECT_EQ(valueOf(t, "valid altitude"), "30 of 40 pairs (75.0 %)");
  EXPECT_EQ(valueOf(t, "frames"), "41 downward (40 pairs, 1.300 s)");
  EXPECT_EQ(valueOf(t, "error altitude raw"), "median 0.338 %, p95 1.122 %, max 5.254 % (n=30)");
  EXPECT_EQ(valueOf(t, "error direction"), "none (n=0)");
  EXPECT_EQ(valueOf(t, "valid skyline"), "40 of 41 forward frames (97.6 %)");

  ReplaySummary no_forward;
  EXPECT_EQ(valueOf(summaryTable(no_forward), "forward camera"), "none in this bundle: roll held neutral");
  EXPECT_EQ(valueOf(summaryTable(no_forward), "error altitude raw"), "(no row error altitude raw)");
}

TEST(ReplayReport, StillsAreSpreadOverTheFlightAndNeverTheFirstFrame) {
  std::vector<int> picked;
  for (int i = 0; i < 90; ++i) {
    if (isStillFrame(i, 90, 3)) picked.push_back(i);
  }
  EXPECT_EQ(picked, (std::vector<int>{22, 45, 67}));
  picked.clear();
  for (int i = 0; i < 2; ++i) {
    if (isStillFrame(i, 2, 3)) picked.push_back(i);
  }
  EXPECT_EQ(picked, (std::vector<int>{1}));
}

}  // namespace
}  // namespace monoalt::runtime
