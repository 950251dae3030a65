// Full-search SAD (SPEC section 3 step 3): integer shifts of real photos are recovered exactly,
// and the production matcher equals the nested-loop reference on every input we can think of.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "monoalt/vision/block_matcher.hpp"
#include "monoalt/vision/feature_blocks.hpp"
#include "monoalt/vision/trust.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTextureNames;
using monoalt::test::vision::greyTexture;
using monoalt::test::vision::integerPair;

/// Where each texture (at scale 0.5) is well textured, with room for shifts of +-40 px.
cv::Point fieldOrigin(const std::string& name) {
  if (name == "aerial_construction_roads_1.jpg") return {48, 960};
  if (name == "aerial_farm_road_nir_1.jpg") return {640, 40};
  return {1200, 400};
}

std::string describe(const MatchResult& m) {
  std::string s = "valid=" + std::to_string(m.valid) + " d=(" + std::to_string(m.dx) + "," + std::to_string(m.dy) +
                  ") sad=" + std::to_string(m.sad_min) + " second=" + std::to_string(m.sad_second) + " n=[";
  for (auto v : m.neighbour_sad) s += std::to_string(v) + " ";
  return s + "] candidates=" + std::to_string(m.candidates);
}

/// matchBlock == matchBlockReference for every block position of the tiling, and the number of
/// blocks that differ (0 expected).
int compareAllTiles(const cv::Mat& current, const cv::Mat& previous, const SearchParams& sp) {
  MatchWorkspace ws;
  int differing = 0;
  for (int by = 0; by + sp.block_size <= current.rows; by += sp.block_size) {
    for (int bx = 0; bx + sp.block_size <= current.cols; bx += sp.block_size) {
      const MatchResult fast = matchBlock(current, previous, bx, by, sp, ws);
      const MatchResult ref = matchBlockReference(current, previous, bx, by, sp);
      if (!(fast == ref)) {
        ++differing;
        ADD_FAILURE() << "block (" << bx << "," << by << ")\n fast " << describe(fast) << "\n ref  " << describe(ref);
      }
    }
  }
  return differing;
}

TEST(BlockMatcher, RecoversIntegerShiftsOfRealTextureExactly) {
  // Includes the search-range limits (+-32, +-16) and one step inside them.
  const std::vector<cv::Point> shifts = {{0, 0}, {7, -3}, {-13, 11}, {31, 15}, {-31, -15}, {32, 16}, {-32, -16}, {32, -9}};
  const SearchParams sp;  // 32x32 blocks, u in [-32, 32], v in [-16, 16]
  MatchWorkspace ws;
  std::vector<BlockTile> tiles;
  for (const auto& name : aerialTextureNames()) {
    const cv::Mat& grey = greyTexture(name, 0.5);
    const cv::Point o = fieldOrigin(name);
    int checked = 0;
    for (const cv::Point s : shifts) {
      SCOPED_TRACE(name + " shift (" + std::to_string(s.x) + "," + std::to_string(s.y) + ")");
      const auto pair = integerPair(grey, o.x, o.y, 640, 240, s.x, s.y);
      selectFeatureBlocks(pair.current, {}, tiles);
      for (const BlockTile& t : tiles) {
        if (!t.feature) continue;
        // The true match must be a candidate: wholly inside the previous field.
        if (t.x + s.x < 0 || t.x + s.x + 32 > 640 || t.y + s.y < 0 || t.y + s.y + 32 > 240) continue;
        const MatchResult m = matchBlock(pair.current, pair.previous, t.x, t.y, sp, ws);
        ASSERT_TRUE(m.valid);
        EXPECT_EQ(m.dx, s.x) << "block (" << t.x << "," << t.y << ")";
        EXPECT_EQ(m.dy, s.y) << "block (" << t.x << "," << t.y << ")";
        EXPECT_EQ(m.sad_min, 0U);
        EXPECT_GT(m.sad_second, 0U);
        // On the limit of the search area the true motion may lie beyond it: not trusted.
        const bool on_edge = std::abs(s.x) == sp.range_x || std::abs(s.y) == sp.range_y;
        if (on_edge) {
          EXPECT_EQ(judgeMatch(m, 32, {}, 0.0), BlockStatus::search_edge);
        }
        ++checked;
      }
    }
    EXPECT_GE(checked, 8 * 30) << name << ": too few feature blocks to mean anything";
  }
}

TEST(BlockMatcher, FastEqualsReferenceOnRealPairsIncludingBorderBlocks) {
  const SearchParams sp;
  for (const auto& name : aerialTextureNames()) {
    const cv::Mat& grey = greyTexture(name, 0.5);
    const cv::Point o = fieldOrigin(name);
    for (const cv::Point s : {cv::Point{5, -2}, cv::Point{-32, 16}, cv::Point{29, -14}}) {
      SCOPED_TRACE(name + " shift (" + std::to_string(s.x) + "," + std::to_string(s.y) + ")");
      const auto pair = integerPair(grey, o.x, o.y, 640, 240, s.x, s.y);
      EXPECT_EQ(compareAllTiles(pair.current, pair.previous, sp), 0);
    }
  }
}

TEST(BlockMatcher, FastEqualsReferenceOnSeededRandomImages) {
  cv::RNG rng(424242);
  MatchWorkspace ws;
  // Search shapes: the default, a small one, one wider than the image allows, and no search.
  const std::vector<SearchParams> shapes = {{32, 32, 16}, {16, 5, 3}, {8, 40, 40}, {32, 0, 0}, {32, 1, 0}};
  int compared = 0;
  for (int trial = 0; trial < 6; ++trial) {
    const test::vision::RandomPair pair = test::vision::randomMatchPair(rng, trial);
    const cv::Mat& current = pair.current;
    const cv::Mat& previous = pair.previous;
    for (const SearchParams& sp : shapes) {
      for (int k = 0; k < 12; ++k) {
        // Any block position, border ones included.
        const cv::Point block = test::vision::randomBlockPosition(rng, current.size(), sp.block_size, k);
        const int bx = block.x, by = block.y;
        const MatchResult fast = matchBlock(current, previous, bx, by, sp, ws);
        const MatchResult ref = matchBlockReference(current, previous, bx, by, sp);
        ASSERT_EQ(fast, ref) << "trial " << trial << " block (" << bx << "," << by << ") bs " << sp.block_size
                             << "\n fast " << describe(fast) << "\n ref  " << describe(ref);
        ++compared;
      }
    }
  }
  EXPECT_EQ(compared, 6 * 5 * 12);
}

TEST(BlockMatcher, FastEqualsReferenceOnViewsIntoLargerImages) {
  // Row stride larger than the width: both matchers must read the view, not the parent.
  const cv::Mat& grey = greyTexture(aerialTextureNames()[2], 0.5);
  const cv::Mat current = grey(cv::Rect(1201, 403, 640, 240));
  const cv::Mat previous = grey(cv::Rect(1197, 405, 640, 240));
  ASSERT_FALSE(current.isContinuous());
  const SearchParams sp;
  MatchWorkspace ws;
  for (const cv::Point b : {cv::Point{0, 0}, cv::Point{608, 208}, cv::Point{320, 96}, cv::Point{17, 150}}) {
    const MatchResult fast = matchBlock(current, previous, b.x, b.y, sp, ws);
    EXPECT_EQ(fast, matchBlockReference(current, previous, b.x, b.y, sp)) << describe(fast);
    if (b.x == 320) {
      EXPECT_EQ(fast.dx, 4);
      EXPECT_EQ(fast.dy, -2);
    }
  }
}

TEST(BlockMatcher, TiesGoToTheFirstCandidateInRasterOrder) {
  // Constant images: every candidate has SAD 0 (or the same SAD), so the best is the first one
  // of the clipped range: dy = max(-range_y, -by), then dx = max(-range_x, -bx).
  const SearchParams sp;
  MatchWorkspace ws;
  for (const auto& levels : {std::pair{100, 100}, std::pair{100, 103}}) {
    const cv::Mat current(240, 640, CV_8UC1, cv::Scalar::all(levels.first));
    const cv::Mat previous(240, 640, CV_8UC1, cv::Scalar::all(levels.second));
    for (int by = 0; by + 32 <= 240; by += 32) {
      for (int bx = 0; bx + 32 <= 640; bx += 32) {
        const MatchResult m = matchBlock(current, previous, bx, by, sp, ws);
        ASSERT_EQ(m, matchBlockReference(current, previous, bx, by, sp)) << describe(m);
        EXPECT_EQ(m.dx, std::max(-sp.range_x, -bx));
        EXPECT_EQ(m.dy, std::max(-sp.range_y, -by));
        const auto sad = static_cast<std::uint32_t>(32 * 32 * std::abs(levels.first - levels.second));
        EXPECT_EQ(m.sad_min, sad);
        EXPECT_EQ(m.sad_second, sad);
        const int w = std::min(sp.range_x, 640 - 32 - bx) - std::max(-sp.range_x, -bx) + 1;
        const int h = std::min(sp.range_y, 240 - 32 - by) - std::max(-sp.range_y, -by) + 1;
        EXPECT_EQ(m.candidates, w * h);
        // The best is the top-left candidate: it has no left or upper neighbour.
        EXPECT_EQ(m.neighbour_sad[0], kNoSad);
        EXPECT_EQ(m.neighbour_sad[2], kNoSad);
        EXPECT_EQ(m.neighbour_sad[1], sad);
        EXPECT_EQ(m.neighbour_sad[3], sad);
      }
    }
  }
}

TEST(BlockMatcher, SecondMinimumAndNeighboursAreTheSadsAtThosePositions) {
  // Recompute SAD_2 and the four neighbours by hand on a real pair with a real minimum.
  const cv::Mat& grey = greyTexture(aerialTextureNames()[1], 0.5);
  const auto pair = integerPair(grey, 640, 40, 640, 240, -6, 4);
  const SearchParams sp{32, 10, 6};
  MatchWorkspace ws;
  const int bx = 288, by = 96;
  const MatchResult m = matchBlock(pair.current, pair.previous, bx, by, sp, ws);
  ASSERT_EQ(m.dx, -6);
  ASSERT_EQ(m.dy, 4);
  auto sadAt = [&](int dx, int dy) {
    return static_cast<std::uint32_t>(cv::norm(pair.current(cv::Rect(bx, by, 32, 32)),
                                               pair.previous(cv::Rect(bx + dx, by + dy, 32, 32)), cv::NORM_L1));
  };
  EXPECT_EQ(m.neighbour_sad[0], sadAt(-7, 4));
  EXPECT_EQ(m.neighbour_sad[1], sadAt(-5, 4));
  EXPECT_EQ(m.neighbour_sad[2], sadAt(-6, 3));
  EXPECT_EQ(m.neighbour_sad[3], sadAt(-6, 5));
  std::uint32_t second = kNoSad;
  for (int dy = -6; dy <= 6; ++dy) {
    for (int dx = -10; dx <= 10; ++dx) {
      if (std::abs(dx + 6) <= 1 && std::abs(dy - 4) <= 1) continue;
      second = std::min(second, sadAt(dx, dy));
    }
  }
  EXPECT_EQ(m.sad_second, second);
  EXPECT_EQ(m.candidates, 21 * 13);
}

TEST(BlockMatcher, RejectsBadInputs) {
  const cv::Mat a(240, 640, CV_8UC1, cv::Scalar::all(0));
  const cv::Mat b(240, 320, CV_8UC1, cv::Scalar::all(0));
  const cv::Mat c(240, 640, CV_8UC3, cv::Scalar::all(0));
  MatchWorkspace ws;
  EXPECT_THROW(matchBlock(a, b, 0, 0, {}, ws), std::invalid_argument);
  EXPECT_THROW(matchBlock(c, c, 0, 0, {}, ws), std::invalid_argument);
  EXPECT_THROW(matchBlock(a, a, 620, 0, {}, ws), std::invalid_argument);
  EXPECT_THROW(matchBlockReference(a, a, 0, 220, {}), std::invalid_argument);
}

}  // namespace
}  // namespace monoalt::vision
