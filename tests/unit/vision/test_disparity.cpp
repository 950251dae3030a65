// Disparity of a frame pair (SPEC section 3 step 7): the plane model recovers an affine
// disparity field exactly despite gross outliers; the paper model is the low quantile.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::altitude {
namespace {

using vision::BlockMotion;
using vision::MotionField;

const cv::Point2d kCentre{319.5, 239.5};

/// A motion field of direction vectors, one per field block (7 x 20, frame-pixel centres), with
/// along-track magnitude mag(x, y) along `direction_deg`.
template <class Magnitude>
MotionField fieldOf(double direction_deg, Magnitude mag) {
  MotionField f;
  f.direction.valid = true;
  f.direction.direction_deg = direction_deg;
  for (int by = 0; by < 7; ++by) {
    for (int bx = 0; bx < 20; ++bx) {
      BlockMotion b;
      b.tile = {bx * 32, by * 32, 100, true};
      b.centre_px = {bx * 32 + 15.5, (by * 32 + 15.5) * 2.0};
      b.status = vision::BlockStatus::trusted;
      const double m = mag(b.centre_px.x, b.centre_px.y, static_cast<int>(f.blocks.size()));
      b.u_px = m * std::cos(direction_deg * core::kDegToRad);
      b.v_px = -m * std::sin(direction_deg * core::kDegToRad);
      b.direction_vector = true;
      f.blocks.push_back(b);
    }
  }
  f.trusted_blocks = f.feature_blocks = static_cast<int>(f.blocks.size());
  return f;
}

TEST(Disparity, AlongTrackIsTheProjectionOnTheTrack) {
  for (double theta : {0.0, 72.0, 90.0, 135.0, 250.0, 359.0}) {
    const double u = 7.5 * std::cos(theta * core::kDegToRad), v = -7.5 * std::sin(theta * core::kDegToRad);
    EXPECT_NEAR(alongTrackPx(u, v, theta), 7.5, 1e-12) << theta;
    EXPECT_NEAR(alongTrackPx(u, v, theta + 180.0), -7.5, 1e-12) << theta;
    EXPECT_NEAR(alongTrackPx(-v, u, theta), 0.0, 1e-12) << theta;  // perpendicular: no along-track part
  }
  EXPECT_DOUBLE_EQ(alongTrackPx(0.0, -10.0, 90.0), 10.0);  // straight ahead, SPEC section 2
}

TEST(Disparity, PlaneRecoversAnAffineFieldDespiteGrossOutliers) {
  // Flat ground seen obliquely: d = a + b (x - cx) + c (y - cy), from 8.2 to 14.4 px over the
  // image. One block in five is replaced by a gross outlier (a tree or a roof: 1.3 to 2.5 times
  // closer, or a moving car: anything), at seeded random blocks.
  const double a = 11.3, b = 0.004, c = -0.006;
  cv::RNG rng(8);
  std::vector<bool> outlier(140, false);
  for (int k = 0; k < 28;) {
    const int i = rng.uniform(0, 140);
    if (!outlier[static_cast<std::size_t>(i)]) {
      outlier[static_cast<std::size_t>(i)] = true;
      ++k;
    }
  }
  for (double theta : {72.0, 90.0, 200.0}) {
    const MotionField f = fieldOf(theta, [&](double x, double y, int i) {
      const double d = a + b * (x - kCentre.x) + c * (y - kCentre.y);
      if (!outlier[static_cast<std::size_t>(i)]) return d;
      return i % 3 == 0 ? d * rng.uniform(1.3, 2.5) : rng.uniform(0.5, 30.0);
    });
    const DisparityResult r = estimateDisparity(f, kCentre, {});
    ASSERT_TRUE(r.valid) << theta;
    EXPECT_NEAR(r.disparity_px, a, 1e-6) << theta;
    EXPECT_NEAR(r.a, a, 1e-6) << theta;
    EXPECT_NEAR(r.b, b, 1e-9) << theta;
    EXPECT_NEAR(r.c, c, 1e-9) << theta;
    EXPECT_GE(r.inliers, 112) << theta;
    EXPECT_LE(r.inliers, 112 + 3) << theta;  // only outliers that happen to land on the plane
  }
}

TEST(Disparity, PlaneIsExactWithoutOutliersAndIgnoresNonDirectionVectors) {
  MotionField f = fieldOf(72.0, [](double x, double y, int) { return 9.0 + 0.002 * (x - 319.5) + 0.001 * (y - 239.5); });
  // Vectors that are not direction vectors (wrong angle, not trusted) must not count.
  for (std::size_t i = 0; i < f.blocks.size(); i += 4) {
    f.blocks[i].direction_vector = false;
    f.blocks[i].u_px *= 5.0;
  }
  const DisparityResult r = estimateDisparity(f, kCentre, {});
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.disparity_px, 9.0, 1e-9);
  EXPECT_EQ(r.inliers, 105);
}

TEST(Disparity, PaperModelIsTheLowQuantile) {
  // Magnitudes 5.0, 5.1, ..., shuffled over the blocks: ground, then trees and roofs above.
  std::vector<double> mags(140);
  for (std::size_t i = 0; i < mags.size(); ++i) mags[i] = 5.0 + 0.1 * double(i);
  cv::RNG rng(20);
  for (std::size_t i = mags.size() - 1; i > 0; --i) std::swap(mags[i], mags[static_cast<std::size_t>(rng.uniform(0, int(i) + 1))]);
  const MotionField f = fieldOf(130.0, [&](double, double, int i) { return mags[static_cast<std::size_t>(i)]; });
  const DisparityResult r = estimateDisparity(f, kCentre, {.model = DisparityModel::paper});
  ASSERT_TRUE(r.valid);
  std::vector<double> sorted = mags;
  std::sort(sorted.begin(), sorted.end());
  // The 0.2 quantile of 140 values lies between the 28th and 29th smallest (any definition).
  EXPECT_GE(r.disparity_px, sorted[27] - 1e-9);
  EXPECT_LE(r.disparity_px, sorted[28] + 1e-9);
  // With 21 values every definition agrees: the 5th smallest (0.2 * 20 = 4).
  MotionField small = f;
  small.blocks.resize(21);
  std::vector<double> first(mags.begin(), mags.begin() + 21);
  std::sort(first.begin(), first.end());
  EXPECT_NEAR(estimateDisparity(small, kCentre, {.model = DisparityModel::paper}).disparity_px, first[4], 1e-9);
  // Another quantile.
  EXPECT_NEAR(estimateDisparity(small, kCentre, {.model = DisparityModel::paper, .quantile = 0.5}).disparity_px, first[10], 1e-9);
}

TEST(Disparity, TooFewVectorsIsInvalid) {
  MotionField f = fieldOf(90.0, [](double, double, int) { return 10.0; });
  for (std::size_t i = 5; i < f.blocks.size(); ++i) f.blocks[i].direction_vector = false;
  EXPECT_FALSE(estimateDisparity(f, kCentre, {}).valid);
  EXPECT_FALSE(estimateDisparity(f, kCentre, {.model = DisparityModel::paper}).valid);
  f.blocks[5].direction_vector = true;
  EXPECT_TRUE(estimateDisparity(f, kCentre, {}).valid);
}

}  // namespace
}  // namespace monoalt::altitude
