// BootClock: an autopilot's time_boot_ms on the receiver's time line, through network jitter,
// reordered datagrams and a reboot of the autopilot.
#include "monoalt/mavlink/boot_clock.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>

namespace monoalt::mavlink {
namespace {

constexpr double kBootAt_s = 1780000000.0;  // the receiver's time of the autopilot's time_boot_ms 0

std::uint32_t ms(double s) { return static_cast<std::uint32_t>(std::lround(1e3 * s)); }

TEST(BootClock, JitterDoesNotMoveTheSamples) {
  // ATTITUDE at 50 Hz over a link that delays each one by 2 ms plus up to 40 ms of jitter (an
  // exponential tail, as a busy Wi-Fi link): the mapped times are the measurement times within
  // the least delay, where the receive times are off by the jitter.
  BootClock clock;
  std::mt19937 rng(7);
  std::exponential_distribution<double> jitter(1.0 / 8e-3);
  double worst_mapped_s = 0.0, mean_receive_error_s = 0.0;
  int n = 0;
  for (int k = 0; k < 3000; ++k) {
    const double boot_s = 10.0 + 0.02 * k;
    const double delay_s = 2e-3 + std::min(jitter(rng), 40e-3);
    const double receive_s = kBootAt_s + boot_s + delay_s;
    const std::optional<double> t = clock.map(ms(boot_s), receive_s);
    ASSERT_TRUE(t.has_value());
    EXPECT_LE(*t, receive_s) << "never later than it arrived";
    if (k >= 50) {  // after the first second
      worst_mapped_s = std::max(worst_mapped_s, std::abs(*t - (kBootAt_s + boot_s)));
      mean_receive_error_s += delay_s;
      ++n;
    }
  }
  mean_receive_error_s /= n;
  EXPECT_LE(worst_mapped_s, 2.5e-3);  // the 2 ms floor and the last 0.5 ms of the jitter
  EXPECT_GE(mean_receive_error_s, 8e-3);
  EXPECT_EQ(clock.reboots(), 0U);
}

TEST(BootClock, ARebootStartsTheMappingAfresh) {
  BootClock clock;
  for (int k = 0; k < 100; ++k) ASSERT_TRUE(clock.map(ms(100.0 + 0.02 * k), kBootAt_s + 100.0 + 0.02 * k + 0.003));
  EXPECT_NEAR(*clock.offset_s(), kBootAt_s + 0.003, 1e-6);
  // Booted again at receiver time kBootAt_s + 110: time_boot_ms starts from 0.
  const double again_s = kBootAt_s + 110.0;
  const std::optional<double> t = clock.map(ms(0.5), again_s + 0.5 + 0.004);
  ASSERT_TRUE(t.has_value());
  EXPECT_EQ(clock.reboots(), 1U);
  EXPECT_NEAR(*t, again_s + 0.5 + 0.004, 1e-6) << "the new offset, not the old one (110 s off)";
  const std::optional<double> u = clock.map(ms(0.52), again_s + 0.52 + 0.001);
  EXPECT_NEAR(*u, again_s + 0.52 + 0.001, 1e-6) << "the less delayed message sets it";
}

TEST(BootClock, AReorderedOrRepeatedMessageIsDropped) {
  BootClock clock;
  ASSERT_TRUE(clock.map(ms(5.00), kBootAt_s + 5.003));
  ASSERT_TRUE(clock.map(ms(5.04), kBootAt_s + 5.043));
  EXPECT_FALSE(clock.map(ms(5.02), kBootAt_s + 5.045)) << "overtaken by a later one";
  EXPECT_FALSE(clock.map(ms(5.04), kBootAt_s + 5.046)) << "repeated";
  EXPECT_EQ(clock.reboots(), 0U);
  EXPECT_NEAR(*clock.map(ms(5.06), kBootAt_s + 5.065), kBootAt_s + 5.063, 1e-6);
}

TEST(BootClock, TheMinimumIsOverTheWindowOnly) {
  // A route that got 30 ms slower for good: after window_s the mapping follows it (it cannot
  // know which of the two is the truth, and an old minimum must not hold for ever: drift).
  BootClock clock(BootClockParams{2.0, 1.0});
  for (int k = 0; k < 100; ++k) clock.map(ms(0.02 * k), kBootAt_s + 0.02 * k + 0.001);
  EXPECT_NEAR(*clock.offset_s(), kBootAt_s + 0.001, 1e-6);
  double offset = 0.0;
  for (int k = 100; k < 300; ++k) {
    clock.map(ms(0.02 * k), kBootAt_s + 0.02 * k + 0.031);
    offset = *clock.offset_s();
    // The last fast message arrived at 1.981 s: it counts until 2 s after that.
    if (0.02 * k + 0.031 <= 1.981 + 2.0 - 1e-6) {
      EXPECT_NEAR(offset, kBootAt_s + 0.001, 1e-6) << k;
    }
  }
  EXPECT_NEAR(offset, kBootAt_s + 0.031, 1e-6);
}

}  // namespace
}  // namespace monoalt::mavlink
