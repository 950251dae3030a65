// Sub-pixel refinement (SPEC section 3 step 4): the fits on exact cost models, and the shift of
// real photos recovered to a few hundredths of a pixel by equiangular and Lucas-Kanade, with the
// parabola measurably worse (pulled toward whole pixels).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include <opencv2/core.hpp>

#include "monoalt/vision/block_matcher.hpp"
#include "monoalt/vision/feature_blocks.hpp"
#include "monoalt/vision/subpixel.hpp"
#include "monoalt/vision/trust.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::vision::frameFloor;
using monoalt::test::vision::integerPair;
using monoalt::test::vision::median;
using monoalt::test::vision::quantileOf;
using monoalt::test::vision::SubpixelSource;

TEST(SubpixelFits, EquiangularIsExactOnAVCone) {
  // S(x) = c + a |x - d| sampled at -1, 0, +1: the V fit returns d for any floor and slope.
  for (double a : {1.0, 250.0, 4000.0}) {
    for (double c : {0.0, 37.0, 9000.0}) {
      for (int i = -10; i <= 10; ++i) {
        const double d = 0.05 * i;
        const auto s = [&](double x) { return c + a * std::abs(x - d); };
        EXPECT_NEAR(equiangularOffset(s(-1), s(0), s(1)), d, 1e-12) << "a " << a << " c " << c;
      }
    }
  }
}

TEST(SubpixelFits, ParabolaIsExactOnAParabolaButBiasedOnAV) {
  for (int i = -10; i <= 10; ++i) {
    const double d = 0.05 * i;
    const auto q = [&](double x) { return 12.0 + 300.0 * (x - d) * (x - d); };
    EXPECT_NEAR(parabolaOffset(q(-1), q(0), q(1)), d, 1e-12);
    // On the V an absolute-difference cost really has, the parabola lands between d and the
    // whole pixel: |offset| = |d| / (2 (1 - |d|)) < |d| for 0 < |d| < 1/2.
    const auto v = [&](double x) { return 12.0 + 300.0 * std::abs(x - d); };
    const double p = parabolaOffset(v(-1), v(0), v(1));
    EXPECT_NEAR(p, d / (2.0 * (1.0 - std::abs(d))), 1e-12);
    if (i != 0 && std::abs(i) != 10) {
      EXPECT_LT(std::abs(p), std::abs(d));
    }
  }
}

TEST(SubpixelFits, ClampAndDegenerateCases) {
  // A cost lower beyond a neighbour than at the centre means the best is not the minimum:
  // the offset is clamped to half a pixel toward it.
  EXPECT_DOUBLE_EQ(equiangularOffset(100.0, 50.0, 10.0), 0.5);
  EXPECT_DOUBLE_EQ(equiangularOffset(10.0, 50.0, 100.0), -0.5);
  EXPECT_DOUBLE_EQ(parabolaOffset(100.0, 50.0, 40.0), 0.5);
  EXPECT_DOUBLE_EQ(parabolaOffset(40.0, 50.0, 100.0), -0.5);
  // Flat or concave: no information, offset 0.
  EXPECT_DOUBLE_EQ(equiangularOffset(7.0, 7.0, 7.0), 0.0);
  EXPECT_DOUBLE_EQ(parabolaOffset(7.0, 7.0, 7.0), 0.0);
  EXPECT_DOUBLE_EQ(parabolaOffset(5.0, 7.0, 5.0), 0.0);
  EXPECT_DOUBLE_EQ(equiangularOffset(5.0, 7.0, 5.0), 0.0);
}

TEST(LucasKanade, FailsOnAFlatBlockAndLeavesTheStartUntouched) {
  const cv::Mat flat(240, 640, CV_8UC1, cv::Scalar::all(90));
  double dx = 1.25, dy = -0.5;
  EXPECT_FALSE(refineLucasKanade(flat, flat, 320, 96, 32, dx, dy));
  EXPECT_EQ(dx, 1.25);
  EXPECT_EQ(dy, -0.5);
  // Horizontal stripes only: the gradient matrix is singular too (aperture problem).
  cv::Mat stripes(240, 640, CV_8UC1);
  for (int y = 0; y < stripes.rows; ++y) stripes.row(y).setTo(cv::Scalar::all((y * 37) % 200));
  EXPECT_FALSE(refineLucasKanade(stripes, stripes, 320, 96, 32, dx, dy));
  EXPECT_EQ(dx, 1.25);
  EXPECT_EQ(dy, -0.5);
}

TEST(LucasKanade, ConvergesToAnIntegerShiftFromAPerturbedStart) {
  const cv::Mat& grey = monoalt::test::vision::greyTexture("aerial_island_town_1.jpg", 0.5);
  const auto pair = integerPair(grey, 1200, 400, 640, 240, 9, -4);
  int refined = 0;
  for (int bx = 64; bx <= 544; bx += 96) {
    double dx = 9.0 + 0.35, dy = -4.0 - 0.3;
    if (!refineLucasKanade(pair.current, pair.previous, bx, 96, 32, dx, dy)) continue;
    ++refined;
    EXPECT_NEAR(dx, 9.0, 0.01) << "block x " << bx;
    EXPECT_NEAR(dy, -4.0, 0.01) << "block x " << bx;
  }
  EXPECT_EQ(refined, 6);
}

struct TextureRegion {
  const char* name;
  cv::Rect region;  ///< full-resolution pixels: 3200x1200 for the crop plus a margin for the shifts
};

const std::vector<TextureRegion> kRegions = {
    {"aerial_island_town_1.jpg", {500, 800, 3320, 1320}},
    {"aerial_farm_road_nir_1.jpg", {140, 0, 3320, 1320}},
    {"aerial_construction_roads_1.jpg", {0, 1200, 3320, 1320}},
};

// Source pixels of previous relative to current, (a, b); the truth is (-a, -b) / 5 output
// pixels. Along one axis (the other whole), and along both, with fractional parts 0.2, 0.4,
// 0.6 and 0.8 on each axis and integer parts up to 9 px.
const std::vector<cv::Point> kShifts1d = {{-1, 0}, {2, 0}, {-13, 0}, {44, 0}, {0, -3}, {0, 4}, {0, 17}, {0, -36}};
const std::vector<cv::Point> kShifts2d = {{-1, -3}, {2, 4}, {-7, 8}, {13, -11}, {-24, 17}, {36, -29}, {-44, 6}, {3, 3}};

struct Errors {
  std::vector<double> equiangular, parabola, lucas_kanade;  ///< |est - truth|, per axis with a fraction
  std::vector<double> parabola_pull, equiangular_pull;      ///< |est - whole| - |truth - whole|
  int blocks = 0;
  int lk_failures = 0;

  void add(double eq, double pa, double lk, double truth) {
    equiangular.push_back(std::abs(eq - truth));
    parabola.push_back(std::abs(pa - truth));
    lucas_kanade.push_back(std::abs(lk - truth));
    const double whole = std::round(truth);
    parabola_pull.push_back(std::abs(pa - whole) - std::abs(truth - whole));
    equiangular_pull.push_back(std::abs(eq - whole) - std::abs(truth - whole));
  }
};

double mean(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? std::nan("") : s / double(v.size());
}

/// Every trusted feature block of every pair: errors of the three refinements on each axis
/// whose truth has a fractional part.
Errors measure(const std::vector<cv::Point>& shifts, double sigma_px, const char* label) {
  constexpr int kFactor = 5;
  constexpr int kMargin = 60;  // source pixels kept around the crop for the shifts
  const SearchParams sp;
  MatchWorkspace ws;
  std::vector<BlockTile> tiles;
  Errors all;
  for (const auto& r : kRegions) {
    const SubpixelSource source(r.name, r.region, kFactor, sigma_px);
    Errors e;
    for (const cv::Point s : shifts) {
      const auto pair = source.pair(kMargin, kMargin, 640, 240, s.x, s.y);
      selectFeatureBlocks(pair.current, {}, tiles);
      std::vector<MatchResult> matches;
      std::vector<const BlockTile*> featured;
      for (const BlockTile& t : tiles) {
        if (!t.feature) continue;
        matches.push_back(matchBlock(pair.current, pair.previous, t.x, t.y, sp, ws));
        featured.push_back(&t);
      }
      const double floor = frameFloor(matches);
      for (std::size_t i = 0; i < matches.size(); ++i) {
        const MatchResult& m = matches[i];
        const BlockTile& t = *featured[i];
        if (judgeMatch(m, 32, {}, floor) != BlockStatus::trusted) continue;
        ++e.blocks;
        const auto& n = m.neighbour_sad;
        const double s0 = m.sad_min;
        const double eq_x = m.dx + equiangularOffset(n[0], s0, n[1]);
        const double eq_y = m.dy + equiangularOffset(n[2], s0, n[3]);
        double lk_x = eq_x, lk_y = eq_y;  // Lucas-Kanade starts where the pipeline starts it
        if (!refineLucasKanade(pair.current, pair.previous, t.x, t.y, 32, lk_x, lk_y)) ++e.lk_failures;
        if (s.x % kFactor != 0) e.add(eq_x, m.dx + parabolaOffset(n[0], s0, n[1]), lk_x, pair.dx);
        if (s.y % kFactor != 0) e.add(eq_y, m.dy + parabolaOffset(n[2], s0, n[3]), lk_y, pair.dy);
      }
    }
    std::printf("[ subpixel ] %-3s %-32s %4d blocks  median |err| eq %.4f  pa %.4f  lk %.4f\n", label, r.name, e.blocks,
                median(e.equiangular), median(e.parabola), median(e.lucas_kanade));
    using Member = std::vector<double> Errors::*;
    for (Member v : {&Errors::equiangular, &Errors::parabola, &Errors::lucas_kanade, &Errors::parabola_pull,
                     &Errors::equiangular_pull}) {
      (all.*v).insert((all.*v).end(), (e.*v).begin(), (e.*v).end());
    }
    all.blocks += e.blocks;
    all.lk_failures += e.lk_failures;
  }
  std::printf("[ subpixel ] %-3s all: %d blocks, %zu samples; |err| px: median / p90 / mean (pull to whole px)\n", label,
              all.blocks, all.equiangular.size());
  std::printf("[ subpixel ] %-3s   equiangular  %.4f / %.4f / %.4f (%+.4f)\n", label, median(all.equiangular),
              quantileOf(all.equiangular, 0.9), mean(all.equiangular), mean(all.equiangular_pull));
  std::printf("[ subpixel ] %-3s   parabola     %.4f / %.4f / %.4f (%+.4f)\n", label, median(all.parabola),
              quantileOf(all.parabola, 0.9), mean(all.parabola), mean(all.parabola_pull));
  std::printf("[ subpixel ] %-3s   lucas-kanade %.4f / %.4f / %.4f (%d failures)\n", label, median(all.lucas_kanade),
              quantileOf(all.lucas_kanade, 0.9), mean(all.lucas_kanade), all.lk_failures);
  return all;
}

// The images are band-limited like a camera's: a Gaussian PSF of sigma 0.8 px, then the 5x5
// box of the downsampling (the pixel's own area); 8-bit rounding is the only noise.
constexpr double kPsfSigma = 0.8;

TEST(SubpixelRefinement, RecoversOneAxisShiftsOfRealPhotos) {
  // One axis fractional, the other whole: the separable fits see a true V.
  const Errors e = measure(kShifts1d, kPsfSigma, "1d");
  ASSERT_GE(e.blocks, 400) << "too few trusted blocks for the statistics to mean anything";
  EXPECT_LT(median(e.equiangular), 0.03);
  EXPECT_LT(quantileOf(e.equiangular, 0.9), 0.05);
  EXPECT_LT(median(e.lucas_kanade), 0.02);
  EXPECT_LT(quantileOf(e.lucas_kanade, 0.9), 0.04);
  EXPECT_LE(e.lk_failures, e.blocks / 50);
  // The parabola is worse on the same blocks, and its error is a pull toward whole pixels.
  EXPECT_GT(median(e.parabola), 2.0 * median(e.equiangular));
  EXPECT_LT(mean(e.parabola_pull), -0.03);
  EXPECT_LT(mean(e.parabola_pull), mean(e.equiangular_pull));
}

TEST(SubpixelRefinement, RecoversTwoAxisShiftsOfRealPhotos) {
  // Both axes fractional. On oriented texture (streets, field edges) the SAD valley is tilted,
  // so each 1-D fit taken at the other axis's whole pixel is pulled: the equiangular error
  // grows; the 2-D gradient refinement does not care.
  const Errors e = measure(kShifts2d, kPsfSigma, "2d");
  ASSERT_GE(e.blocks, 400) << "too few trusted blocks for the statistics to mean anything";
  EXPECT_LT(median(e.equiangular), 0.10);
  EXPECT_LT(median(e.lucas_kanade), 0.02);
  EXPECT_LT(quantileOf(e.lucas_kanade, 0.9), 0.04);
  EXPECT_LT(median(e.lucas_kanade), 0.5 * median(e.equiangular));
  EXPECT_LE(e.lk_failures, e.blocks / 50);
  EXPECT_GT(median(e.parabola), 1.25 * median(e.equiangular));
  EXPECT_LT(mean(e.parabola_pull), -0.03);
  EXPECT_LT(mean(e.parabola_pull), mean(e.equiangular_pull));
}

}  // namespace
}  // namespace monoalt::vision
