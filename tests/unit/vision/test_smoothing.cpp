// The Lucas-Kanade pre-smoothing (GaussianSmoother): within one grey level of the exact
// convolution, bytes identical on every SIMD target the machine has, flat images unchanged, and
// any size down to one pixel.
#include <gtest/gtest.h>

#include <hwy/targets.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/vision/smoothing.hpp"
#include "target_mock.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTextureNames;
using monoalt::test::vision::greyTexture;
using monoalt::test::vision::TargetMock;

/// The exact convolution in double precision with the same truncated kernel (radius ceil(3 sigma),
/// replicated border).
cv::Mat exactSmooth(const cv::Mat& src, double sigma) {
  const int r = static_cast<int>(std::ceil(3.0 * sigma));
  cv::Mat k(2 * r + 1, 1, CV_64F);
  for (int i = -r; i <= r; ++i) k.at<double>(i + r) = std::exp(-0.5 * i * i / (sigma * sigma));
  k /= cv::sum(k)[0];
  cv::Mat f, out;
  src.convertTo(f, CV_64F);
  cv::sepFilter2D(f, out, CV_64F, k, k, {-1, -1}, 0.0, cv::BORDER_REPLICATE);
  return out;
}

double maxError(const cv::Mat& smoothed, const cv::Mat& exact) {
  cv::Mat s;
  smoothed.convertTo(s, CV_64F);
  double worst = 0.0;
  cv::minMaxLoc(cv::abs(s - exact), nullptr, &worst);
  return worst;
}

cv::Mat randomImage(cv::Size size, std::uint32_t seed) {
  std::mt19937 rng(seed);
  cv::Mat m(size, CV_8UC1);
  for (int y = 0; y < m.rows; ++y) {
    for (int x = 0; x < m.cols; ++x) m.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(rng() & 0xFF);
  }
  return m;
}

TEST(GaussianSmoother, WithinOneGreyLevelOfTheExactConvolution) {
  for (const double sigma : {0.3, 0.8, 1.5, 3.0, 5.0}) {
    GaussianSmoother smoother(sigma);
    // Rounding to whole levels leaves up to 0.5; each of the two passes floors 2 r + 1 products
    // (within r + 1 units of 1/256 after the bias) and has 2 r taps within 1/131072 of exact (the
    // centre tap takes up their sum), each error at most 255 grey levels' worth.
    const int r = smoother.radius();
    const double bound = 0.5 + 2.0 * (r + 1) / 256.0 + 2.0 * (2.0 * r) * 255.0 / 131072.0;
    cv::Mat out;
    double worst = 0.0;
    for (const std::string& tex : aerialTextureNames()) {
      const cv::Mat field = greyTexture(tex, 0.5)(cv::Rect(50, 60, 640, 240)).clone();
      smoother.apply(field, out);
      worst = std::max(worst, maxError(out, exactSmooth(field, sigma)));
    }
    const cv::Mat noise = randomImage({203, 77}, 3);
    smoother.apply(noise, out);
    worst = std::max(worst, maxError(out, exactSmooth(noise, sigma)));
    EXPECT_LE(worst, bound) << "sigma " << sigma;
    std::cout << "sigma " << sigma << ": max error " << worst << " grey levels (bound " << bound << ")\n";
  }
}

TEST(GaussianSmoother, CloseToOpenCvGaussianBlur) {
  GaussianSmoother smoother(1.5);
  cv::Mat ours, theirs;
  for (const std::string& tex : aerialTextureNames()) {
    const cv::Mat field = greyTexture(tex, 0.5)(cv::Rect(50, 60, 640, 240)).clone();
    smoother.apply(field, ours);
    cv::GaussianBlur(field, theirs, {0, 0}, 1.5, 1.5, cv::BORDER_REPLICATE);
    EXPECT_LE(cv::norm(ours, theirs, cv::NORM_INF), 1.0) << tex;
  }
}

TEST(GaussianSmoother, FlatImagesStayFlat) {
  cv::Mat out;
  for (const double sigma : {0.2, 1.5, 5.0}) {
    GaussianSmoother smoother(sigma);
    for (const int level : {0, 1, 127, 200, 254, 255}) {
      const cv::Mat flat(37, 70, CV_8UC1, cv::Scalar(level));
      smoother.apply(flat, out);
      EXPECT_EQ(cv::countNonZero(out != level), 0) << "level " << level << " sigma " << sigma;
    }
  }
}

TEST(GaussianSmoother, EveryTargetGivesTheSameBytes) {
  const cv::Mat field = greyTexture(aerialTextureNames().front(), 0.5)(cv::Rect(10, 10, 651, 243)).clone();
  const cv::Mat noise = randomImage({45, 19}, 11);
  GaussianSmoother smoother(1.5);
  cv::Mat field_first, noise_first, out;
  int targets = 0;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    const TargetMock mock(target);
    smoother.apply(field, out);
    if (field_first.empty()) field_first = out.clone();
    EXPECT_EQ(cv::norm(out, field_first, cv::NORM_INF), 0.0) << hwy::TargetName(target);
    smoother.apply(noise, out);
    if (noise_first.empty()) noise_first = out.clone();
    EXPECT_EQ(cv::norm(out, noise_first, cv::NORM_INF), 0.0) << hwy::TargetName(target);
    ++targets;
  }
  EXPECT_GE(targets, 2);
}

TEST(GaussianSmoother, AnySizeDownToOnePixel) {
  GaussianSmoother smoother(1.5);
  cv::Mat out;
  for (const cv::Size size : {cv::Size(1, 1), cv::Size(1, 9), cv::Size(9, 1), cv::Size(3, 2), cv::Size(31, 5)}) {
    const cv::Mat img = randomImage(size, 5);
    smoother.apply(img, out);
    ASSERT_EQ(out.size(), size);
    EXPECT_LE(maxError(out, exactSmooth(img, 1.5)), 0.55) << size;
  }
  const cv::Mat view = randomImage({64, 64}, 9)(cv::Rect(3, 5, 40, 30));  // a strided view
  smoother.apply(view, out);
  EXPECT_LE(maxError(out, exactSmooth(view.clone(), 1.5)), 0.55);
  EXPECT_THROW(smoother.apply(cv::Mat(4, 4, CV_8UC3), out), std::invalid_argument);
  EXPECT_THROW(GaussianSmoother(0.0), std::invalid_argument);
}

}  // namespace
}  // namespace monoalt::vision
