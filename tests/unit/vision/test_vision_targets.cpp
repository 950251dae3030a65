// Feature-block selection and the Lucas-Kanade refinement run SIMD kernels dispatched at run time
// (Highway: SSSE3, SSE4, AVX2, AVX-512 and the portable fallback). The dispatcher only runs the
// best target the machine has, so these tests force each supported target in turn: the edge-point
// counts and the adaptive threshold against OpenCV's Sobel on real photographs, odd sizes (kernel
// tails, image edges) and random images; the refined motion bit for bit the same on every target,
// blocks at the image border included. (The block matcher has its own: test_block_matcher_targets.)
#include <gtest/gtest.h>

#include <hwy/targets.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/vision/feature_blocks.hpp"
#include "monoalt/vision/smoothing.hpp"
#include "monoalt/vision/subpixel.hpp"
#include "target_mock.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTextureNames;
using monoalt::test::vision::greyTexture;

using monoalt::test::vision::TargetMock;

/// The plain reference: cv::Sobel (replicated border), the documented quantile, counts per tile.
struct Expected {
  int threshold;
  std::vector<int> edge_points;
};

Expected expected(const cv::Mat& grey, const FeatureParams& p) {
  cv::Mat gx, gy;
  cv::Sobel(grey, gx, CV_16S, 1, 0, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
  cv::Sobel(grey, gy, CV_16S, 0, 1, 3, 1.0, 0.0, cv::BORDER_REPLICATE);
  cv::Mat mag = cv::abs(gx) + cv::abs(gy);
  mag.convertTo(mag, CV_32S);
  const int bs = p.block_size;
  const cv::Mat tiled = mag(cv::Rect(0, 0, grey.cols / bs * bs, grey.rows / bs * bs)).clone();
  Expected e{p.sobel_threshold, {}};
  if (p.rule == FeatureRule::adaptive && !tiled.empty()) {
    std::vector<int> v(tiled.begin<int>(), tiled.end<int>());
    const auto k = static_cast<std::size_t>(p.adaptive_quantile * double(v.size()));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    e.threshold = std::clamp(v[k], p.min_sobel_threshold, std::max(p.min_sobel_threshold, p.sobel_threshold));
  }
  for (int y = 0; y + bs <= grey.rows; y += bs) {
    for (int x = 0; x + bs <= grey.cols; x += bs) {
      e.edge_points.push_back(cv::countNonZero(tiled(cv::Rect(x, y, bs, bs)) >= e.threshold));
    }
  }
  return e;
}

/// Differences from the reference on one image (0 when all counts and the threshold agree).
int differences(const cv::Mat& grey, const FeatureParams& p) {
  std::vector<BlockTile> tiles;
  const FeatureStats stats = selectFeatureBlocks(grey, p, tiles);
  const Expected e = expected(grey, p);
  int n = stats.threshold == e.threshold ? 0 : 1;
  if (tiles.size() != e.edge_points.size()) return n + 1000;
  for (std::size_t i = 0; i < tiles.size(); ++i) n += tiles[i].edge_points == e.edge_points[i] ? 0 : 1;
  return n;
}

TEST(FeatureBlocksTargets, EveryTargetCountsLikeOpenCvSobel) {
  const FeatureParams adaptive{.rule = FeatureRule::adaptive};
  const FeatureParams paper{.rule = FeatureRule::paper};
  const FeatureParams small_blocks{.block_size = 12, .rule = FeatureRule::adaptive};  // a kernel tail per block
  std::mt19937 rng(7);
  int targets = 0;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    TargetMock mock(target);
    ++targets;
    const std::string name = hwy::TargetName(target);
    for (const std::string& tex : aerialTextureNames()) {
      const cv::Mat& grey = greyTexture(tex, 0.5);
      const cv::Mat field = grey(cv::Rect(100, 100, 640, 240)).clone();
      EXPECT_EQ(differences(field, adaptive), 0) << name << " " << tex;
      EXPECT_EQ(differences(field, paper), 0) << name << " " << tex;
      // The tiles stop short of the image: the Sobel reads real pixels beyond the last tile.
      const cv::Mat odd = grey(cv::Rect(37, 11, 651, 250)).clone();
      EXPECT_EQ(differences(odd, adaptive), 0) << name << " " << tex << " 651x250";
      EXPECT_EQ(differences(odd, small_blocks), 0) << name << " " << tex << " 12 px blocks";
    }
    for (const cv::Size size : {cv::Size(33, 40), cv::Size(64, 64), cv::Size(97, 35)}) {
      cv::Mat noise(size, CV_8UC1);
      for (int y = 0; y < noise.rows; ++y) {
        for (int x = 0; x < noise.cols; ++x) noise.at<std::uint8_t>(y, x) = static_cast<std::uint8_t>(rng() & 0xFF);
      }
      EXPECT_EQ(differences(noise, adaptive), 0) << name << " random " << size;
      EXPECT_EQ(differences(noise, FeatureParams{.block_size = 8, .rule = FeatureRule::adaptive}), 0)
          << name << " random 8 px blocks " << size;
    }
  }
  EXPECT_GE(targets, 2) << "expected the portable fallback and at least one SIMD target";
}

/// Every block of a smoothed real pair moved by a sub-pixel shift, refined from the integer match
/// nearest the truth (off by a pixel at most, as after block matching); block sizes whose rows
/// are not a multiple of any target's lanes included, and the one-pixel ring at the border.
std::vector<double> refinedMotions(const cv::Mat& current, const cv::Mat& previous, int bs) {
  std::vector<double> out;
  for (int y = 0; y + bs <= current.rows; y += bs) {
    for (int x = 0; x + bs <= current.cols; x += bs) {
      double dx = -2.0, dy = 1.0;
      const bool ok = refineLucasKanade(current, previous, x, y, bs, dx, dy);
      out.insert(out.end(), {ok ? 1.0 : 0.0, dx, dy});
    }
  }
  return out;
}

TEST(LucasKanadeTargets, EveryTargetRefinesToTheSameBitsAndTheTruth) {
  const cv::Mat& grey = greyTexture(aerialTextureNames().front(), 0.5);
  // previous(p) = grey(p + (2.3, -0.6)): what `current` shows at p, `previous` shows at p - (2.3, -0.6),
  // so every block's motion (SPEC section 2: previous minus current) is (-2.3, 0.6).
  cv::Mat previous;
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 2.3, 0, 1, -0.6);
  cv::warpAffine(grey(cv::Rect(300, 300, 260, 200)), previous, shift, {260, 200}, cv::INTER_CUBIC | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REFLECT);
  const cv::Mat current = grey(cv::Rect(300, 300, 260, 200)).clone();
  GaussianSmoother smoother(1.5);
  cv::Mat sp, sc;
  smoother.apply(previous, sp);
  smoother.apply(current, sc);
  for (const int bs : {32, 20, 7}) {
    std::vector<double> first;
    int targets = 0;
    for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
      TargetMock mock(target);
      const std::vector<double> motions = refinedMotions(sc, sp, bs);
      if (first.empty()) first = motions;
      EXPECT_EQ(motions, first) << hwy::TargetName(target) << ", " << bs << " px blocks";
      ++targets;
    }
    EXPECT_GE(targets, 2);
    // And what they agree on is a refinement: the median block within a quarter pixel of the truth
    // from a start a pixel off (a sanity check of the kernels; test_subpixel holds the accuracy).
    std::vector<double> errors;
    for (std::size_t i = 0; i < first.size(); i += 3) {
      if (first[i] == 1.0) errors.push_back(std::hypot(first[i + 1] + 2.3, first[i + 2] - 0.6));
    }
    ASSERT_GT(errors.size(), first.size() / 3 / 2) << bs << " px blocks";
    std::nth_element(errors.begin(), errors.begin() + static_cast<std::ptrdiff_t>(errors.size() / 2), errors.end());
    EXPECT_LT(errors[errors.size() / 2], 0.25) << bs << " px blocks";
    std::cout << bs << " px blocks: median error " << errors[errors.size() / 2] << " px\n";
  }
}

}  // namespace
}  // namespace monoalt::vision
