// The production block matcher dispatches at run time to one of several SIMD builds of its kernel
// (Highway: SSSE3, SSE4, AVX2, AVX-512, and the portable fallback). The dispatcher only ever runs
// the best one the machine has, so this test forces each target the machine supports in turn and
// checks matchBlock == matchBlockReference on real pairs and on random images for every one, in
// both of its forms (box sums per block, or shared for the image and searched from a hint).
#include <gtest/gtest.h>

#include <hwy/targets.h>

#include <opencv2/core.hpp>
#include <iostream>
#include <string>
#include <vector>

#include "monoalt/vision/block_matcher.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision::detail {
const char* dispatchedTargetName();  // src/vision/sad_kernels.cpp
}  // namespace monoalt::vision::detail

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTextureNames;
using monoalt::test::vision::greyTexture;
using monoalt::test::vision::integerPair;

/// Restores the normal dispatch when a test ends, even on failure.
struct TargetMock {
  explicit TargetMock(std::int64_t target) { hwy::SetSupportedTargetsForTest(target); }
  ~TargetMock() { hwy::SetSupportedTargetsForTest(0); }
  TargetMock(const TargetMock&) = delete;
  TargetMock& operator=(const TargetMock&) = delete;
};

/// The matcher's two forms (box sums per block, or built once for the image and searched from a
/// hint) against the reference; the hint is any displacement, right, wrong or outside the range.
bool sameAsReference(const cv::Mat& current, const cv::Mat& previous, const BlockSums& sums, int bx, int by,
                     const SearchParams& sp, MatchWorkspace& ws, MatchHint hint) {
  const MatchResult ref = matchBlockReference(current, previous, bx, by, sp);
  return matchBlock(current, previous, bx, by, sp, ws) == ref &&
         matchBlock(current, previous, sums, bx, by, sp, ws, hint) == ref &&
         matchBlock(current, previous, sums, bx, by, sp, ws, {}) == ref;
}

int compareAllTiles(const cv::Mat& current, const cv::Mat& previous, const SearchParams& sp, cv::Point hint) {
  MatchWorkspace ws;
  BlockSums sums;
  sums.build(previous);
  int differing = 0;
  for (int by = 0; by + sp.block_size <= current.rows; by += sp.block_size) {
    for (int bx = 0; bx + sp.block_size <= current.cols; bx += sp.block_size) {
      if (!sameAsReference(current, previous, sums, bx, by, sp, ws, {true, hint.x, hint.y})) ++differing;
    }
  }
  return differing;
}

int compareRandom(std::uint64_t seed) {
  cv::RNG rng(seed);
  MatchWorkspace ws;
  const std::vector<SearchParams> shapes = {{32, 32, 16}, {16, 5, 3}, {8, 40, 40}, {32, 0, 0}, {32, 1, 0}, {24, 7, 9}};
  int differing = 0;
  for (int trial = 0; trial < 8; ++trial) {
    // Full-range noise (SADs beyond 16 bits), two-level noise (ties everywhere), a shifted copy
    // (a real minimum) and an inverted shifted copy (every SAD large).
    const test::vision::RandomPair pair = test::vision::randomMatchPair(rng, trial);
    const cv::Mat& current = pair.current;
    const cv::Mat& previous = pair.previous;
    BlockSums sums;
    sums.build(previous);
    for (const SearchParams& sp : shapes) {
      for (int k = 0; k < 10; ++k) {
        const cv::Point block = test::vision::randomBlockPosition(rng, current.size(), sp.block_size, k);
        const MatchHint hint{true, rng.uniform(-sp.range_x - 3, sp.range_x + 4), rng.uniform(-sp.range_y - 3, sp.range_y + 4)};
        if (!sameAsReference(current, previous, sums, block.x, block.y, sp, ws, hint)) ++differing;
      }
    }
  }
  return differing;
}

TEST(BlockMatcherTargets, EverySupportedSimdTargetEqualsTheReference) {
  const std::vector<std::int64_t> targets = hwy::SupportedAndGeneratedTargets();
  ASSERT_FALSE(targets.empty());
  const SearchParams sp;
  const cv::Mat& grey = greyTexture(aerialTextureNames().front(), 0.5);
  std::string checked;
  for (const std::int64_t target : targets) {
    const TargetMock mock(target);
    const std::string name = hwy::TargetName(target);
    checked += " " + name;
    SCOPED_TRACE("target " + name);
    EXPECT_EQ(std::string(detail::dispatchedTargetName()), name);
    EXPECT_EQ(compareRandom(20260 + static_cast<std::uint64_t>(target)), 0);
    for (const cv::Point s : {cv::Point{5, -2}, cv::Point{-32, 16}}) {
      const auto pair = integerPair(grey, 48, 960, 640, 240, s.x, s.y);
      // Hinted with the true motion, and with one far from it.
      EXPECT_EQ(compareAllTiles(pair.current, pair.previous, sp, s), 0);
      EXPECT_EQ(compareAllTiles(pair.current, pair.previous, sp, {-s.x / 2 + 9, -s.y}), 0);
    }
  }
  std::cout << "block matcher checked on targets:" << checked << " (default dispatch: "
            << detail::dispatchedTargetName() << ")\n";
}

}  // namespace
}  // namespace monoalt::vision
