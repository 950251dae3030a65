// The GPS fixes against the frames in time: one line with both spans when they do not overlap.
#include <gtest/gtest.h>

#include <string>

#include "monoalt/core/time.hpp"
#include "monoalt/runtime/time_overlap.hpp"

namespace monoalt::runtime {
namespace {

const double kT0 = core::utcSeconds(2026, 5, 28, 10 * 3600.0);  // 2026-05-28 10:00:00

struct OverlapCase {
  const char* name;
  TimeSpan fixes;
  TimeSpan frames;
  const char* says;  ///< "" when the spans overlap, else a part of the line
};

void PrintTo(const OverlapCase& c, std::ostream* os) { *os << c.name; }

class TimeOverlap : public ::testing::TestWithParam<OverlapCase> {};

TEST_P(TimeOverlap, SaysSoOnlyWhenTheSpansMiss) {
  const OverlapCase& c = GetParam();
  const std::string line = timeOverlapProblem(c.fixes, c.frames);
  if (std::string(c.says).empty()) {
    EXPECT_TRUE(line.empty()) << line;
    return;
  }
  EXPECT_NE(line.find(c.says), std::string::npos) << line;
  EXPECT_EQ(line.find('\n'), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(
    Spans, TimeOverlap,
    ::testing::Values(OverlapCase{"same", {kT0 - 1, kT0 + 3}, {kT0, kT0 + 2}, ""},
                      OverlapCase{"fixes_inside", {kT0 + 0.5, kT0 + 1}, {kT0, kT0 + 2}, ""},
                      OverlapCase{"touching", {kT0 + 2, kT0 + 4}, {kT0, kT0 + 2}, ""},
                      OverlapCase{"no_fixes", {}, {kT0, kT0 + 2}, ""},
                      OverlapCase{
                          "a_day_later",
                          {kT0 + 86400 - 1, kT0 + 86400 + 3},
                          {kT0, kT0 + 2},
                          "the GPS fixes (2026-05-29T09:59:59.000Z to 2026-05-29T10:00:03.000Z) and the frames "
                          "(2026-05-28T10:00:00.000Z to 2026-05-28T10:00:02.000Z) do not overlap in time (the fixes "
                          "begin 24.0 h after the last frame)"},
                      OverlapCase{"an_hour_before",
                                  {kT0 - 3600 - 4, kT0 - 3600},
                                  {kT0, kT0 + 2},
                                  "(the fixes end 1.0 h before the first frame)"},
                      // Frame times from a camera that was never set: near 1970, or negative.
                      OverlapCase{"negative_frames",
                                  {kT0, kT0 + 4},
                                  {-2.0, 1.0},
                                  "the frames (1969-12-31T23:59:58.000Z to 1970-01-01T00:00:01.000Z)"}),
    [](const ::testing::TestParamInfo<OverlapCase>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace monoalt::runtime
