// gpsd's live fixes screened as replay screens a log (issue 14): what no small fixed-wing can fly
// never reaches the ground speed, and the operator hears of it once per kind, then as a count.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "monoalt/runtime/live_fix_screen.hpp"

namespace monoalt::runtime {
namespace {

/// 10 Hz fixes flying east at 12 m/s from (45 N, 7 E).
core::GpsFix fixAt(int k) {
  core::GpsFix f;
  f.utc_s = 1780000000.0 + 0.1 * k;
  f.has_position = true;
  f.lat_deg = 45.0;
  f.lon_deg = 7.0 + 1.2 * k / 78'846.0;  // 1.2 m per fix at 45 degrees
  f.speed_mps = 12.0;
  f.course_deg = 90.0;
  f.quality = 1;
  return f;
}

TEST(LiveFixScreen, AbsurdSpeedsAndJumpsAreDroppedAndWarnedOncePerKind) {
  std::vector<std::string> warnings;
  LiveFixScreen screen({}, [&](const std::string& w) { warnings.push_back(w); });
  std::vector<core::GpsFix> in;
  for (int k = 0; k < 30; ++k) in.push_back(fixAt(k));
  in[10].speed_mps = 12000.0;   // a receiver's speed 1000 times too large
  in[11].speed_mps = 12000.0;
  in[20].lat_deg += 0.05;       // 5.6 km off in 0.1 s
  const std::vector<core::GpsFix> out = screen.plausible(in, 0.0);
  ASSERT_EQ(out.size(), 27U);
  for (const core::GpsFix& f : out) {
    EXPECT_LT(f.speed_mps, 60.0);
    EXPECT_LT(std::abs(f.lat_deg - 45.0), 1e-6);
  }
  EXPECT_EQ(screen.rejected(gps::Implausible::speed), 2U);
  EXPECT_EQ(screen.rejected(gps::Implausible::position_jump), 1U);
  ASSERT_EQ(warnings.size(), 2U);  // one per kind, not one per fix
  EXPECT_NE(warnings[0].find("gps: fix at 2026-05-28T20:26:41.000Z rejected as implausible speed: speed 12000.0 m/s "
                             "above 60.0 m/s (gps.max_speed_mps)"),
            std::string::npos)
      << warnings[0];
  EXPECT_NE(warnings[1].find("implausible position jump"), std::string::npos) << warnings[1];
  EXPECT_NE(warnings[1].find("gps.jump_margin_m"), std::string::npos) << warnings[1];
}

TEST(LiveFixScreen, AReceiverThatKeepsLyingIsCountedEveryTenSeconds) {
  std::vector<std::string> warnings;
  LiveFixScreen screen({}, [&](const std::string& w) { warnings.push_back(w); });
  EXPECT_EQ(screen.plausible({fixAt(0)}, 0.0).size(), 1U);
  int k = 1;
  for (int i = 0; i < 250; ++i, ++k) {
    const double now = 0.1 * i;
    core::GpsFix f = fixAt(k);
    f.speed_mps = 900.0;
    EXPECT_TRUE(screen.plausible({f}, now).empty());
  }
  // At 0 s, 10 s and 20 s: the first with the fix, the others with the count.
  ASSERT_EQ(warnings.size(), 3U);
  EXPECT_EQ(warnings[0].find("so far"), std::string::npos);
  EXPECT_NE(warnings[1].find("; 101 rejected so far"), std::string::npos) << warnings[1];
  // Once the receiver is sane again its fixes pass: the reference is the last plausible fix.
  EXPECT_EQ(screen.plausible({fixAt(k)}, 26.0).size(), 1U);
}

TEST(PlausibilityScreen, TheSameRuleAsTheLogReader) {
  // A log of the fixes above, with one absurd speed, parsed by parseNmea: the same epoch rejected.
  gps::PlausibilityScreen screen;
  core::GpsFix bad = fixAt(3);
  bad.speed_mps = 75.0;
  EXPECT_FALSE(screen.screen(fixAt(2)).has_value());
  const auto why = screen.screen(bad);
  ASSERT_TRUE(why.has_value());
  EXPECT_EQ(why->kind, gps::Implausible::speed);
  EXPECT_EQ(why->what, "speed 75.0 m/s above 60.0 m/s");
  // An acceleration of 40 m/s2 against the last plausible fix (not against the rejected one).
  core::GpsFix jumpy = fixAt(4);
  jumpy.speed_mps = 20.0;
  const auto accel = screen.screen(jumpy);
  ASSERT_TRUE(accel.has_value());
  EXPECT_EQ(accel->kind, gps::Implausible::acceleration);
  EXPECT_FALSE(screen.screen(fixAt(5)).has_value());
  // gpsd started again on an earlier time: no bound from later fixes (no negative time steps in
  // the message), the new stream is screened from its own first fix.
  core::GpsFix restarted = fixAt(1);
  restarted.lon_deg += 0.001;  // 79 m from the last reference, 0.4 s "before" it
  EXPECT_FALSE(screen.screen(restarted).has_value());
  core::GpsFix next = fixAt(2);
  next.speed_mps = 75.0;
  ASSERT_TRUE(screen.screen(next).has_value());
}

}  // namespace
}  // namespace monoalt::runtime
