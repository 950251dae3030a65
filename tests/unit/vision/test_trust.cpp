// Trust filter (SPEC section 3 step 5): repeated texture is ambiguous, occlusion is high_sad,
// correct matches on sharp real texture are trusted by the adaptive rule, and the paper's
// absolute rule rejects most of them.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include <opencv2/core.hpp>

#include "monoalt/vision/block_matcher.hpp"
#include "monoalt/vision/feature_blocks.hpp"
#include "monoalt/vision/trust.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::vision::frameFloor;
using monoalt::test::vision::greyTexture;
using monoalt::test::vision::ShiftedPair;
using monoalt::test::vision::SubpixelSource;
using monoalt::test::vision::withNoise;

const TrustParams kPaper{.rule = TrustRule::paper};
const TrustParams kAdaptive{.rule = TrustRule::adaptive};

/// An exact V-cone S(i, j) = floor + sx |i - ox| + sy |j - oy| around a best match at (0, 0),
/// as the matcher would report it (the parameters are chosen to give whole SADs).
MatchResult cone(double floor, double sx, double sy, double ox, double oy, std::uint32_t second) {
  auto s = [&](int i, int j) { return static_cast<std::uint32_t>(floor + sx * std::abs(i - ox) + sy * std::abs(j - oy)); };
  MatchResult m;
  m.valid = true;
  m.sad_min = s(0, 0);
  m.neighbour_sad = {s(-1, 0), s(1, 0), s(0, -1), s(0, 1)};
  m.sad_second = second;
  m.candidates = 65 * 33;
  return m;
}

TEST(SadCone, RecoversTheConeItWasSampledFrom) {
  const MatchResult m = cone(1200, 4000, 2400, 0.25, -0.375, 30000);
  const SadCone c = sadCone(m);
  EXPECT_DOUBLE_EQ(c.slope_x, 4000.0);
  EXPECT_DOUBLE_EQ(c.slope_y, 2400.0);
  EXPECT_DOUBLE_EQ(c.offset_x, 0.25);
  EXPECT_DOUBLE_EQ(c.offset_y, -0.375);
  EXPECT_DOUBLE_EQ(c.floor, 1200.0);
}

TEST(JudgeMatch, RulesAtTheirBoundaries) {
  // One row per case; thresholds computed from the documented parameters, one SAD either side.
  const double area = 32.0 * 32.0;
  const auto paper_limit = static_cast<std::uint32_t>(kPaper.epsilon * area);
  const auto paper_gap = static_cast<std::uint32_t>(kPaper.alpha * area);
  MatchResult edge = cone(0, 3000, 3000, 0, 0, 50000);
  edge.neighbour_sad[1] = kNoSad;  // best on the right edge of the search area
  MatchResult flat = cone(5000, 0, 0, 0, 0, 50000);

  // Adaptive: floor 3000 against a mean slope of 2000 (floor_ratio 1.0 -> limit 2000) and a
  // frame floor (noise_ratio 2.5); both must be exceeded to reject.
  const double f_lo = 3000.0 / kAdaptive.noise_ratio + 10.0;  // frame floor making 3000 not exceed it
  const double f_hi = 3000.0 / kAdaptive.noise_ratio - 10.0;  // making 3000 exceed it
  const MatchResult high_floor = cone(3000, 2000, 2000, 0, 0, 60000);
  const MatchResult low_floor = cone(1900, 2000, 2000, 0, 0, 60000);
  // Adaptive (b): gap against second_ratio * gentler slope (0.5 * 1000 = 500).
  const MatchResult near_second = cone(0, 4000, 1000, 0, 0, 499);
  const MatchResult far_second = cone(0, 4000, 1000, 0, 0, 501);

  struct Row {
    const char* what;
    MatchResult m;
    TrustParams params;
    double frame_floor;
    BlockStatus want;
  };
  const std::vector<Row> rows = {
      {"invalid", MatchResult{}, kAdaptive, 0.0, BlockStatus::no_candidate},
      {"invalid paper", MatchResult{}, kPaper, 0.0, BlockStatus::no_candidate},
      {"search edge", edge, kAdaptive, 0.0, BlockStatus::search_edge},
      {"search edge paper", edge, kPaper, 0.0, BlockStatus::search_edge},
      {"paper sad at limit", cone(paper_limit, 3000, 3000, 0, 0, paper_limit + paper_gap + 1), kPaper, 0.0,
       BlockStatus::trusted},
      {"paper sad over limit", cone(paper_limit + 1, 3000, 3000, 0, 0, paper_limit + paper_gap + 2), kPaper, 0.0,
       BlockStatus::high_sad},
      {"paper gap short", cone(100, 3000, 3000, 0, 0, 100 + paper_gap - 1), kPaper, 0.0, BlockStatus::ambiguous},
      {"paper gap enough", cone(100, 3000, 3000, 0, 0, 100 + paper_gap), kPaper, 0.0, BlockStatus::trusted},
      {"adaptive flat surface", flat, kAdaptive, 0.0, BlockStatus::high_sad},
      {"adaptive floor over slope and frame", high_floor, kAdaptive, f_hi, BlockStatus::high_sad},
      {"adaptive floor over slope, frame noisy", high_floor, kAdaptive, f_lo, BlockStatus::trusted},
      {"adaptive floor under slope", low_floor, kAdaptive, 0.0, BlockStatus::trusted},
      {"adaptive second too close", near_second, kAdaptive, 0.0, BlockStatus::ambiguous},
      {"adaptive second far enough", far_second, kAdaptive, 0.0, BlockStatus::trusted},
      {"adaptive no second candidate", cone(0, 4000, 1000, 0, 0, kNoSad), kAdaptive, 0.0, BlockStatus::trusted},
  };
  for (const Row& r : rows) {
    EXPECT_EQ(judgeMatch(r.m, 32, r.params, r.frame_floor), r.want)
        << r.what << ": got " << blockStatusName(judgeMatch(r.m, 32, r.params, r.frame_floor)) << ", want "
        << blockStatusName(r.want);
  }
}

/// Matches of every feature block of a pair, with the status under `params`.
struct Judged {
  BlockTile tile;
  MatchResult match;
  BlockStatus status;
};
std::vector<Judged> judgeAll(const ShiftedPair& pair, const TrustParams& params) {
  std::vector<BlockTile> tiles;
  selectFeatureBlocks(pair.current, {}, tiles);
  MatchWorkspace ws;
  std::vector<Judged> out;
  std::vector<MatchResult> matches;
  for (const BlockTile& t : tiles) {
    if (!t.feature) continue;
    out.push_back({t, matchBlock(pair.current, pair.previous, t.x, t.y, {}, ws), BlockStatus::featureless});
    matches.push_back(out.back().match);
  }
  const double floor = frameFloor(matches);
  for (Judged& j : out) j.status = judgeMatch(j.match, 32, params, floor);
  return out;
}

TEST(TrustFilter, RepeatedTextureIsAmbiguous) {
  // A real texture repeated every 8 columns (crop rows, a fence): the true shift (3, 2) has
  // copies at 3 + 8k, as good up to the noise; with independent sensor noise on both images.
  const cv::Mat& grey = greyTexture("aerial_island_town_1.jpg", 0.5);
  cv::Mat strip = grey(cv::Rect(1300, 400, 8, 260));
  cv::Mat periodic;
  cv::repeat(strip, 1, 90, periodic);  // 720 x 260
  ShiftedPair pair;
  pair.current = withNoise(periodic(cv::Rect(40, 10, 640, 240)), 1.0, 11);
  pair.previous = withNoise(periodic(cv::Rect(37, 8, 640, 240)), 1.0, 12);
  for (const TrustParams& params : {kAdaptive, kPaper}) {
    SCOPED_TRACE(params.rule == TrustRule::paper ? "paper" : "adaptive");
    const auto judged = judgeAll(pair, params);
    int ambiguous = 0, judged_count = 0;
    for (const Judged& j : judged) {
      if (j.status == BlockStatus::search_edge) continue;
      ++judged_count;
      ambiguous += j.status == BlockStatus::ambiguous ? 1 : 0;
      EXPECT_EQ(j.status, BlockStatus::ambiguous) << "block (" << j.tile.x << "," << j.tile.y << ") " << blockStatusName(j.status)
                                                  << " d=(" << j.match.dx << "," << j.match.dy << ")";
      // The best copy is one of the true ones: the period is what makes it ambiguous.
      EXPECT_EQ(((j.match.dx - 3) % 8 + 8) % 8, 0);
      EXPECT_EQ(j.match.dy, 2);
    }
    EXPECT_GE(judged_count, 100);
    std::printf("[ trust ] periodic texture (%s): %d / %d judged blocks ambiguous\n",
                params.rule == TrustRule::paper ? "paper" : "adaptive", ambiguous, judged_count);
  }
}

/// Sharp real texture moved by (-2.4, 1.6) px with sensor noise; then the previous image from
/// column `x_cover` on is replaced by another photo, as if a large object covered it. Blocks
/// whose whole search window lies in the replaced part have no true match.
ShiftedPair occludedPair(int x_cover) {
  const SubpixelSource town("aerial_island_town_1.jpg", {500, 800, 3320, 1320}, 5, 0.0);
  ShiftedPair pair = town.pair(60, 60, 640, 240, 12, -8);
  pair.current = withNoise(pair.current, 1.0, 21);
  pair.previous = withNoise(pair.previous, 1.0, 22);
  const cv::Mat& other = greyTexture("aerial_farm_road_nir_1.jpg", 0.5);
  other(cv::Rect(700, 100, 640 - x_cover, 240)).copyTo(pair.previous(cv::Rect(x_cover, 0, 640 - x_cover, 240)));
  return pair;
}

struct OcclusionCounts {
  std::map<BlockStatus, int> occluded, clear;
  int occluded_judged = 0;  ///< occluded blocks not on the search edge
  int occluded_trusted = 0;
  int clear_total = 0;
};

OcclusionCounts judgeOcclusion(int x_cover, const TrustParams& params) {
  const ShiftedPair pair = occludedPair(x_cover);
  OcclusionCounts c;
  for (const Judged& j : judgeAll(pair, params)) {
    if (j.tile.x - 32 >= x_cover) {
      ++c.occluded[j.status];
      if (j.status == BlockStatus::search_edge) continue;
      ++c.occluded_judged;
      if (j.status == BlockStatus::trusted) {
        ++c.occluded_trusted;
        const SadCone cone = sadCone(j.match);
        ADD_FAILURE() << "occluded block (" << j.tile.x << "," << j.tile.y << ") trusted: d=(" << j.match.dx << ","
                      << j.match.dy << ") sad " << j.match.sad_min << " floor " << cone.floor << " slopes "
                      << cone.slope_x << "/" << cone.slope_y << " second " << j.match.sad_second;
      } else {
        EXPECT_EQ(j.status, BlockStatus::high_sad)
            << "occluded block (" << j.tile.x << "," << j.tile.y << ") " << blockStatusName(j.status);
      }
    } else if (j.tile.x + 64 <= x_cover) {
      ++c.clear[j.status];
      ++c.clear_total;
    }
  }
  for (const auto& [what, counts] : {std::pair{"occluded", c.occluded}, std::pair{"clear", c.clear}}) {
    std::printf("[ trust ] %s, cover from x=%d: %s blocks:", params.rule == TrustRule::paper ? "paper" : "adaptive",
                x_cover, what);
    for (const auto& [s, n] : counts) std::printf(" %s %d", blockStatusName(s), n);
    std::printf("\n");
  }
  return c;
}

TEST(TrustFilter, OcclusionIsHighSad) {
  // The right third of the previous image covered: 5 columns of blocks occluded, 10 clear.
  for (const TrustParams& params : {kAdaptive, kPaper}) {
    SCOPED_TRACE(params.rule == TrustRule::paper ? "paper" : "adaptive");
    OcclusionCounts c = judgeOcclusion(448, params);
    EXPECT_GE(c.occluded_judged, 20);
    EXPECT_EQ(c.occluded_trusted, 0);
    EXPECT_EQ(c.occluded[BlockStatus::high_sad], c.occluded_judged);
    if (params.rule == TrustRule::adaptive) {
      // The rest of the frame is unaffected: its blocks are still trusted.
      EXPECT_GE(c.clear[BlockStatus::trusted], c.clear_total * 95 / 100);
      EXPECT_GE(c.clear_total, 60);
    }
  }
}

// BUG (src/vision/trust.cpp, adaptive rule (a)): when more than half of the feature blocks are
// occluded, the frame's median floor is itself an occluded floor, and since a block is only
// rejected if its floor exceeds BOTH floor_ratio * slope AND noise_ratio * frame_floor, matches
// with floor/slope ~ 100 (no match at all) are trusted with random vectors. Disabled so the
// suite stays green; enable once fixed.
TEST(TrustFilter, MajorityOcclusionIsNotTrusted) {
  // 7 columns of blocks occluded, 10 clear, 3 partly: the occluded ones are the majority.
  OcclusionCounts c = judgeOcclusion(352, kAdaptive);
  EXPECT_GE(c.occluded_judged, 30);
  EXPECT_EQ(c.occluded_trusted, 0);
  EXPECT_EQ(c.occluded[BlockStatus::high_sad], c.occluded_judged);
  EXPECT_GE(c.clear[BlockStatus::trusted], c.clear_total * 95 / 100);
}

TEST(TrustFilter, SharpCorrectMatchesAreTrustedButFailThePaperRule) {
  // Sharp photos (no blur beyond the pixel's own area), sub-pixel motion and sensor noise of
  // sigma 1.5. A correct integer match (one of the whole pixels around the truth) on a sharp
  // block still has a whole-pixel SAD above the paper's 5 grey levels per pixel.
  struct Source {
    const char* name;
    cv::Rect region;
  };
  const std::vector<Source> sources = {{"aerial_island_town_1.jpg", {500, 800, 3320, 1320}},
                                       {"aerial_farm_road_nir_1.jpg", {140, 0, 3320, 1320}},
                                       {"aerial_construction_roads_1.jpg", {0, 1200, 3320, 1320}}};
  const std::vector<cv::Point> shifts = {{-7, 8}, {13, -11}, {-2, 4}};
  int correct = 0, adaptive_trusted = 0, paper_high = 0, wrong = 0, wrong_trusted = 0;
  double town_paper_rejects = 0.0;
  std::uint64_t seed = 100;
  for (const Source& s : sources) {
    const SubpixelSource src(s.name, s.region, 5, 0.0);
    int n = 0, a_ok = 0, p_high = 0, bad = 0;
    for (const cv::Point sh : shifts) {
      ShiftedPair pair = src.pair(60, 60, 640, 240, sh.x, sh.y);
      pair.current = withNoise(pair.current, 1.5, ++seed);
      pair.previous = withNoise(pair.previous, 1.5, ++seed);
      const auto adaptive = judgeAll(pair, kAdaptive);
      const auto paper = judgeAll(pair, kPaper);
      ASSERT_EQ(adaptive.size(), paper.size());
      for (std::size_t i = 0; i < adaptive.size(); ++i) {
        const Judged& j = adaptive[i];
        if (j.status == BlockStatus::search_edge) continue;
        if (std::abs(j.match.dx - pair.dx) >= 1.0 || std::abs(j.match.dy - pair.dy) >= 1.0) {
          // A wrong integer match (low-contrast or repetitive block): must not be trusted.
          ++bad;
          if (j.status == BlockStatus::trusted) {
            ++wrong_trusted;
            ADD_FAILURE() << s.name << " block (" << j.tile.x << "," << j.tile.y << ") trusted a wrong match d=("
                          << j.match.dx << "," << j.match.dy << "), truth (" << pair.dx << "," << pair.dy << ")";
          }
          continue;
        }
        ++n;
        a_ok += j.status == BlockStatus::trusted ? 1 : 0;
        p_high += paper[i].status == BlockStatus::high_sad ? 1 : 0;
      }
    }
    std::printf("[ trust ] %-32s %4d correct matches: adaptive trusts %5.1f%%, paper rejects %5.1f%% as high_sad"
                " (%d wrong integer matches)\n",
                s.name, n, 100.0 * a_ok / n, 100.0 * p_high / n, bad);
    if (std::string(s.name) == "aerial_island_town_1.jpg") town_paper_rejects = double(p_high) / n;
    correct += n;
    adaptive_trusted += a_ok;
    paper_high += p_high;
    wrong += bad;
  }
  std::printf("[ trust ] all %d correct: adaptive trusts %.1f%%, paper rejects %.1f%%; %d wrong, %d of them trusted\n",
              correct, 100.0 * adaptive_trusted / correct, 100.0 * paper_high / correct, wrong, wrong_trusted);
  ASSERT_GE(correct, 300);
  EXPECT_GE(adaptive_trusted, correct * 95 / 100);
  EXPECT_LE(wrong, correct / 20);
  // The sharp urban scene: the paper rule throws away nearly every correct match (SPEC: 93%).
  EXPECT_GE(town_paper_rejects, 0.9);
  EXPECT_GE(paper_high, correct * 4 / 10);
}

}  // namespace
}  // namespace monoalt::vision
