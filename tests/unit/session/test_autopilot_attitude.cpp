// The autopilot's attitude track: interpolation to the two field times of a pair, the refusal to
// extrapolate or bridge a gap, and the wait of a downward frame for it.
#include "monoalt/session/autopilot_attitude.hpp"

#include <gtest/gtest.h>

#include <cmath>

namespace monoalt::session {
namespace {

constexpr double kT0 = 1780000000.0;

TEST(AutopilotAttitudeTrack, InterpolatesBothFieldTimesBetweenTheSamplesAroundThem) {
  // 50 Hz of a roll of 5 deg at 0.5 Hz, pitch 2 deg at 0.3 Hz, yaw at 3 deg/s: the field times
  // 16.7 ms apart fall between samples.
  AutopilotAttitudeTrack track;
  const auto roll = [](double t) { return 5.0 * std::sin(2.0 * M_PI * 0.5 * t); };
  const auto pitch = [](double t) { return 2.0 * std::cos(2.0 * M_PI * 0.3 * t); };
  for (int k = 0; k <= 100; ++k) {
    const double t = 0.02 * k;
    track.add({kT0 + t, roll(t), pitch(t), 3.0 * t});
  }
  double worst_deg = 0.0, worst_change_deg = 0.0;
  for (double t = 0.05; t < 1.9; t += 0.0333667) {
    const double t1 = t + 1.0 / 59.94;
    const auto both = track.between(kT0 + t, kT0 + t1);
    ASSERT_TRUE(both.has_value()) << t;
    worst_deg =
        std::max({worst_deg, std::abs(both->first.roll_deg - roll(t)), std::abs(both->second.pitch_deg - pitch(t1))});
    // What the compensation removes: the change between the fields.
    worst_change_deg =
        std::max({worst_change_deg, std::abs((both->second.roll_deg - both->first.roll_deg) - (roll(t1) - roll(t))),
                  std::abs((both->second.yaw_deg - both->first.yaw_deg) - 3.0 * (t1 - t))});
  }
  // Linear interpolation of A sin(wt) over 20 ms: A w^2 dt^2 / 8 = 0.0025 deg at most.
  EXPECT_LE(worst_deg, 0.0025);
  EXPECT_LE(worst_change_deg, 0.0025);
}

TEST(AutopilotAttitudeTrack, NeverExtrapolatesNorBridgesAGap) {
  AutopilotAttitudeTrack track;
  for (double t : {0.0, 0.02, 0.04, 0.2, 0.22}) track.add({kT0 + t, 1.0, 2.0, 3.0});
  EXPECT_TRUE(track.between(kT0 + 0.005, kT0 + 0.04));
  EXPECT_FALSE(track.between(kT0 + 0.03, kT0 + 0.05)) << "after the newest sample but one: a 160 ms gap";
  EXPECT_FALSE(track.between(kT0 + 0.21, kT0 + 0.225)) << "after the newest sample";
  EXPECT_FALSE(track.between(kT0 - 0.01, kT0 + 0.01)) << "before the first sample";
  EXPECT_TRUE(track.between(kT0 + 0.2, kT0 + 0.22)) << "exactly on samples";
  track.add({kT0 + 0.21, 9.0, 9.0, 9.0});
  EXPECT_EQ(track.size(), 5U) << "a sample not after the newest is ignored";
}

TEST(AutopilotAttitudeTrack, YawTakesTheShorterWayRound) {
  AutopilotAttitudeTrack track;
  track.add({kT0, 0.0, 0.0, 179.0});
  track.add({kT0 + 0.02, 0.0, 0.0, -179.0});
  const auto both = track.between(kT0 + 0.005, kT0 + 0.015);
  ASSERT_TRUE(both.has_value());
  EXPECT_NEAR(both->first.yaw_deg, 179.5, 1e-4);  // times of 1.78e9 s: 0.24 us steps
  EXPECT_NEAR(both->second.yaw_deg - both->first.yaw_deg, 1.0, 1e-4);
}

TEST(AutopilotFrameReady, RowsOfTheWaitForTheAutopilot) {
  const double nan = core::kNaN;
  struct Row {
    double latest_s, now_s;
    bool ready;
    const char* why;
  };
  // The frame's second field at t1 = 10 s.
  const Row rows[] = {
      {nan, nan, true, "no ATTITUDE yet: nothing to wait for (as off)"},
      {9.70, nan, true, "the stream silent for more than kAutopilotStale_s: nothing to wait for"},
      {9.80, nan, false, "the stream live, its newest sample before the second field"},
      {9.99, 10.0999, false, "still within the hold"},
      {9.99, 10.1, true, "held kMaxAutopilotHold_s: measured without the late sample (as off)"},
      {10.0, nan, true, "a sample at the second field"},
      {10.01, nan, true, "a sample after it"},
  };
  for (const Row& r : rows) EXPECT_EQ(autopilotFrameReady(10.0, r.latest_s, r.now_s), r.ready) << r.why;
}

}  // namespace
}  // namespace monoalt::session
