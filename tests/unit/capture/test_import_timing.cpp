// The pure parts of `monoalt import`: UTC text, frame times from container timestamps, and the
// field order told from a recording's motion.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "monoalt/capture/field_order.hpp"
#include "monoalt/capture/frame_timing.hpp"
#include "monoalt/core/time.hpp"
#include "support/test_data.hpp"

namespace monoalt::capture {
namespace {

TEST(ParseUtc, IsoAndEpochSecondsAgreeAndNonsenseIsRefused) {
  ASSERT_TRUE(core::parseUtc("2026-05-28T20:26:40Z").has_value());
  EXPECT_DOUBLE_EQ(*core::parseUtc("2026-05-28T20:26:40Z"), 1780000000.0);
  EXPECT_DOUBLE_EQ(*core::parseUtc("2026-05-28 20:26:40.25"), 1780000000.25);
  EXPECT_DOUBLE_EQ(*core::parseUtc("2026-05-28T22:26:40.000000+02:00"), 1780000000.0);
  EXPECT_DOUBLE_EQ(*core::parseUtc("2026-05-28T15:26:40-0500"), 1780000000.0);
  EXPECT_DOUBLE_EQ(*core::parseUtc(" 1780000000.5 "), 1780000000.5);
  EXPECT_DOUBLE_EQ(*core::parseUtc("2024-02-29T00:00:00Z"), core::utcSeconds(2024, 2, 29, 0.0));
  for (const char* bad : {"", "yesterday", "2026-13-01T00:00:00Z", "2025-02-29T00:00:00Z", "2026-05-28T24:00:00Z",
                          "2026-05-28T20:26:40Q", "2026-05-28T20:26", "1e9", "-5", "2026-05-28T20:26:40.Z"}) {
    EXPECT_FALSE(core::parseUtc(bad).has_value()) << bad;
  }
}

TEST(FrameTimer, TimesFollowTheTimestampsAndCountDropsRepeatsAndDisorder) {
  const double period = 1001.0 / 30000.0;
  FrameTimer timer(period);
  EXPECT_TRUE(timer.accept(5.0, false));  // the first picture is the start
  EXPECT_TRUE(timer.accept(5.0 + period, false));
  EXPECT_FALSE(timer.accept(5.0 + 2 * period, true));   // the same pixels again
  EXPECT_TRUE(timer.accept(5.0 + 4 * period, false));   // 2 slots without a new picture
  EXPECT_FALSE(timer.accept(5.0 + 4 * period, false));  // the same time twice
  EXPECT_FALSE(timer.accept(5.0 + 3 * period, false));  // back in time
  EXPECT_TRUE(timer.accept(NAN, false));                // no time: one period on
  const std::vector<double> utc = timer.utcTimes(1000.0);
  ASSERT_EQ(utc.size(), 4U);
  EXPECT_DOUBLE_EQ(utc[0], 1000.0);
  EXPECT_NEAR(utc[1], 1000.0 + period, 1e-9);
  EXPECT_NEAR(utc[2], 1000.0 + 4 * period, 1e-9);
  EXPECT_NEAR(utc[3], 1000.0 + 5 * period, 1e-9);
  const FrameTimingStats& s = timer.stats();
  EXPECT_EQ(s.pictures, 7U);
  EXPECT_EQ(s.kept, 4U);
  EXPECT_EQ(s.repeated, 1U);
  EXPECT_EQ(s.gaps, 1U);
  EXPECT_EQ(s.dropped, 2U);  // the repeat's slot and one more: two pictures with nothing new
  EXPECT_EQ(s.out_of_order, 2U);
  EXPECT_EQ(s.untimed, 1U);
  EXPECT_TRUE(s.on_grid);
}

TEST(FrameTimer, MillisecondTimestampsOfAFrameClockComeBackOnItsGrid) {
  // Matroska's 1 ms time base: each NTSC frame's time rounded, +-0.5 ms of a 33.4 ms period, a 3 %
  // error on one pair's baseline. The camera's clock runs 40 ppm fast of the nominal rate.
  const double period = 1001.0 / 30000.0 * (1.0 - 40e-6);
  FrameTimer timer(1001.0 / 30000.0);
  for (int k = 0; k < 900; ++k) {
    if (k == 300) continue;  // one lost
    ASSERT_TRUE(timer.accept(std::round((0.2 + k * period) * 1000.0) / 1000.0, false));
  }
  const std::vector<double> utc = timer.utcTimes(50.0);
  ASSERT_TRUE(timer.stats().on_grid);
  EXPECT_NEAR(timer.stats().grid_period_s, period, 1e-8);
  EXPECT_LE(timer.stats().grid_residual_max_s, 0.0006);
  EXPECT_EQ(timer.stats().dropped, 1U);
  double worst = 0.0;
  for (std::size_t i = 1; i < utc.size(); ++i) {
    const double baseline = utc[i] - utc[i - 1];
    const double truth = (i == 300 ? 2.0 : 1.0) * period;
    worst = std::max(worst, std::abs(baseline - truth) / truth);
  }
  EXPECT_LT(worst, 1e-5);  // each pair's time step to 10 ppm, not 3 %
}

TEST(FrameTimer, AnIrregularClockKeepsItsOwnTimes) {
  // A webcam's variable frame rate: 20 to 47 ms steps, no grid.
  FrameTimer timer(1.0 / 30.0);
  const double steps[] = {0.020, 0.047, 0.022, 0.045, 0.021, 0.046, 0.024};
  double t = 0.0;
  ASSERT_TRUE(timer.accept(t, false));
  for (const double d : steps) ASSERT_TRUE(timer.accept(t += d, false));
  const std::vector<double> utc = timer.utcTimes(10.0);
  EXPECT_FALSE(timer.stats().on_grid);
  EXPECT_NEAR(utc.back(), 10.0 + t, 1e-12);
}

/// Frames of a scene moving `step` pixels per field to the right, each field sampled at its own
/// time: the order of `first` (0 top, 1 bottom) then the other, or both at once when progressive.
std::vector<cv::Mat> movingScene(double step, int first, bool progressive) {
  const cv::Mat& tex = test::aerialTexture("aerial_farm_road_nir_1.jpg");
  cv::Mat grey;
  cv::cvtColor(tex, grey, cv::COLOR_BGR2GRAY);
  std::vector<cv::Mat> frames;
  for (int n = 0; n < 20; ++n) {
    cv::Mat frame(240, 320, CV_8UC1);
    for (int parity = 0; parity < 2; ++parity) {
      const int slot = progressive ? 0 : (parity == first ? 0 : 1);
      const double x = 40.0 + step * (2 * n + slot);
      const cv::Matx23d shift(1, 0, -x, 0, 1, -40.0);
      cv::Mat view;
      cv::warpAffine(grey, view, shift, frame.size(), cv::INTER_LINEAR);
      for (int r = parity; r < frame.rows; r += 2) view.row(r).copyTo(frame.row(r));
    }
    frames.push_back(frame);
  }
  return frames;
}

TEST(VideoFieldOrder, TheMotionBetweenFieldsTellsTopFirstBottomFirstAndProgressive) {
  for (const double step : {1.5, 4.0, 9.0}) {
    EXPECT_EQ(estimateFieldOrder(movingScene(step, 0, false)).order, VideoFieldOrder::top_first) << step;
    EXPECT_EQ(estimateFieldOrder(movingScene(step, 1, false)).order, VideoFieldOrder::bottom_first) << step;
    EXPECT_EQ(estimateFieldOrder(movingScene(step, 0, true)).order, VideoFieldOrder::progressive) << step;
  }
  const FieldOrderEstimate top = estimateFieldOrder(movingScene(4.0, 0, false));
  EXPECT_NEAR(top.ratio, 1.0, 0.15);
  EXPECT_EQ(top.pairs_used, 19);
  EXPECT_NEAR(estimateFieldOrder(movingScene(4.0, 1, false)).ratio, 1.0 / 3.0, 0.08);
}

TEST(VideoFieldOrder, AStillSceneOrTooFewFramesIsUnknown) {
  EXPECT_EQ(estimateFieldOrder(movingScene(0.0, 0, false)).order, VideoFieldOrder::unknown);
  const std::vector<cv::Mat> frames = movingScene(4.0, 0, false);
  EXPECT_EQ(estimateFieldOrder({frames.begin(), frames.begin() + 3}).order, VideoFieldOrder::unknown);
  EXPECT_EQ(estimateFieldOrder({}).order, VideoFieldOrder::unknown);
}

}  // namespace
}  // namespace monoalt::capture
