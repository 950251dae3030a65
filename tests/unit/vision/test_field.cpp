// Field extraction (SPEC section 3 step 1): parity, grey conversion, YUYV luma, progressive.
#include <gtest/gtest.h>

#include <stdexcept>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/vision/field.hpp"
#include "support/test_data.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTexture;
using monoalt::test::aerialTextureNames;

constexpr FieldParams kTop{true, FieldParity::top};
constexpr FieldParams kBottom{true, FieldParity::bottom};
constexpr FieldParams kProgressive{false, FieldParity::top};

/// A 640x480 BGR frame cut from a real photo.
cv::Mat realFrame(const std::string& name) { return aerialTexture(name, 0.25)(cv::Rect(100, 60, 640, 480)).clone(); }

int maxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  double m = 0.0;
  cv::minMaxLoc(cv::abs(cv::Mat_<int>(a) - cv::Mat_<int>(b)), nullptr, &m);
  return static_cast<int>(m);
}

TEST(FieldExtraction, RowScaleAndOffsetFollowTheParity) {
  EXPECT_EQ(rowScale(kTop), 2);
  EXPECT_EQ(rowScale(kBottom), 2);
  EXPECT_EQ(rowScale(kProgressive), 1);
  EXPECT_EQ(rowOffset(kTop), 0);
  EXPECT_EQ(rowOffset(kBottom), 1);
  EXPECT_EQ(rowOffset({false, FieldParity::bottom}), 0);  // progressive has no field to pick
}

TEST(FieldExtraction, TopTakesEvenRowsAndBottomOddRowsOfAGreyFrame) {
  for (const auto& name : aerialTextureNames()) {
    SCOPED_TRACE(name);
    cv::Mat grey;
    cv::cvtColor(realFrame(name), grey, cv::COLOR_BGR2GRAY);
    cv::Mat top, bottom;
    extractField(grey, kTop, top);
    extractField(grey, kBottom, bottom);
    ASSERT_EQ(top.size(), cv::Size(640, 240));
    ASSERT_EQ(bottom.size(), cv::Size(640, 240));
    ASSERT_EQ(top.type(), CV_8UC1);
    for (int r = 0; r < 240; ++r) {
      ASSERT_EQ(cv::norm(top.row(r), grey.row(2 * r), cv::NORM_INF), 0.0) << "top field row " << r;
      ASSERT_EQ(cv::norm(bottom.row(r), grey.row(2 * r + 1), cv::NORM_INF), 0.0) << "bottom field row " << r;
    }
  }
}

TEST(FieldExtraction, OddFrameHeightKeepsEveryRowOfItsField) {
  cv::Mat grey;
  cv::cvtColor(aerialTexture(aerialTextureNames()[2], 0.25)(cv::Rect(0, 0, 320, 241)), grey, cv::COLOR_BGR2GRAY);
  cv::Mat top, bottom;
  extractField(grey, kTop, top);
  extractField(grey, kBottom, bottom);
  ASSERT_EQ(top.rows, 121);  // rows 0, 2, ..., 240
  ASSERT_EQ(bottom.rows, 120);  // rows 1, 3, ..., 239
  EXPECT_EQ(cv::norm(top.row(120), grey.row(240), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(bottom.row(119), grey.row(239), cv::NORM_INF), 0.0);
}

TEST(FieldExtraction, BgrToGreyMatchesOpenCvWithinOneLevel) {
  // Real photos, and uniform random colours so that every channel value occurs.
  std::vector<cv::Mat> frames;
  for (const auto& name : aerialTextureNames()) frames.push_back(realFrame(name));
  cv::Mat noise(480, 640, CV_8UC3);
  cv::RNG rng(20150101);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  frames.push_back(noise);
  for (const cv::Mat& bgr : frames) {
    cv::Mat want;
    cv::cvtColor(bgr, want, cv::COLOR_BGR2GRAY);
    cv::Mat progressive, top, bottom;
    extractField(bgr, kProgressive, progressive);
    extractField(bgr, kTop, top);
    extractField(bgr, kBottom, bottom);
    ASSERT_EQ(progressive.size(), bgr.size());
    ASSERT_EQ(progressive.type(), CV_8UC1);
    EXPECT_LE(maxAbsDiff(progressive, want), 1);
    cv::Mat want_top(240, 640, CV_8UC1), want_bottom(240, 640, CV_8UC1);
    for (int r = 0; r < 240; ++r) {
      want.row(2 * r).copyTo(want_top.row(r));
      want.row(2 * r + 1).copyTo(want_bottom.row(r));
    }
    EXPECT_LE(maxAbsDiff(top, want_top), 1);
    EXPECT_LE(maxAbsDiff(bottom, want_bottom), 1);
  }
}

TEST(FieldExtraction, YuyvTakesTheLumaBytes) {
  // Random YUYV bytes; OpenCV's YUY2->grey conversion is the independent reference for "Y".
  cv::Mat yuyv(480, 640, CV_8UC2);
  cv::RNG rng(7);
  rng.fill(yuyv, cv::RNG::UNIFORM, 0, 256);
  cv::Mat want;
  cv::cvtColor(yuyv, want, cv::COLOR_YUV2GRAY_YUY2);
  cv::Mat progressive, bottom;
  extractField(yuyv, kProgressive, progressive);
  extractField(yuyv, kBottom, bottom);
  ASSERT_EQ(progressive.size(), cv::Size(640, 480));
  EXPECT_EQ(cv::norm(progressive, want, cv::NORM_INF), 0.0);
  ASSERT_EQ(bottom.size(), cv::Size(640, 240));
  for (int r = 0; r < 240; ++r) ASSERT_EQ(cv::norm(bottom.row(r), want.row(2 * r + 1), cv::NORM_INF), 0.0);
}

TEST(FieldExtraction, ProgressiveGreyPassesThrough) {
  cv::Mat grey;
  cv::cvtColor(realFrame(aerialTextureNames()[0]), grey, cv::COLOR_BGR2GRAY);
  cv::Mat out;
  extractField(grey, kProgressive, out);
  ASSERT_EQ(out.size(), grey.size());
  EXPECT_EQ(cv::norm(out, grey, cv::NORM_INF), 0.0);
}

TEST(FieldExtraction, RegionOfInterestInputIsRead) {
  // A view into a larger frame (row stride != width) must give the same field as its copy.
  const cv::Mat& bgr = aerialTexture(aerialTextureNames()[1], 0.25);
  const cv::Mat view = bgr(cv::Rect(33, 17, 640, 480));
  ASSERT_FALSE(view.isContinuous());
  cv::Mat from_view, from_copy;
  extractField(view, kBottom, from_view);
  extractField(view.clone(), kBottom, from_copy);
  EXPECT_EQ(cv::norm(from_view, from_copy, cv::NORM_INF), 0.0);
}

TEST(FieldExtraction, RejectsUnsupportedTypes) {
  cv::Mat out;
  EXPECT_THROW(extractField(cv::Mat(), kTop, out), std::invalid_argument);
  EXPECT_THROW(extractField(cv::Mat(480, 640, CV_8UC4, cv::Scalar::all(0)), kTop, out), std::invalid_argument);
  EXPECT_THROW(extractField(cv::Mat(480, 640, CV_16UC1, cv::Scalar::all(0)), kTop, out), std::invalid_argument);
  EXPECT_THROW(extractField(cv::Mat(480, 640, CV_32FC1, cv::Scalar::all(0)), kTop, out), std::invalid_argument);
}

}  // namespace
}  // namespace monoalt::vision
