// The downward stages joined (MotionAnalyser): interlaced fields are matched on the field grid
// and their rows scaled by two, so vertical and horizontal motion of the same number of frame
// pixels give the same along-track disparity; and textureless noisy ground gives no direction.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <thread>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/motion_field.hpp"
#include "vision_fixtures.hpp"

namespace monoalt::vision {
namespace {

using monoalt::test::aerialTexture;
using monoalt::test::vision::median;
using monoalt::test::vision::withNoise;
using monoalt::test::vision::wrapDeg180;

/// Two BGR 640x480 frames cut from a real photo (scale 0.5) so that the ground moves by the
/// integer (u, v) frame pixels: the previous crop starts at (x0 - u, y0 - v).
struct Frames {
  cv::Mat previous, current;
};
Frames framesMovedBy(const std::string& name, cv::Point origin, int u, int v) {
  const cv::Mat& bgr = aerialTexture(name, 0.5);
  return {bgr(cv::Rect(origin.x - u, origin.y - v, 640, 480)).clone(), bgr(cv::Rect(origin.x, origin.y, 640, 480)).clone()};
}

struct Along {
  MotionField field;
  double median_along_px = 0.0;
  altitude::DisparityResult plane, paper;
};

Along analyseFrames(const Frames& f, const MotionParams& params) {
  MotionAnalyser analyser(params);
  cv::Mat prev, cur;
  extractField(f.previous, params.field, prev);
  extractField(f.current, params.field, cur);
  Along a;
  a.field = analyser.analyse(prev, cur);
  std::vector<double> along;
  for (const BlockMotion& b : a.field.blocks) {
    if (b.direction_vector) along.push_back(altitude::alongTrackPx(b.u_px, b.v_px, a.field.direction.direction_deg));
  }
  a.median_along_px = median(along);
  a.plane = altitude::estimateDisparity(a.field, params.principal_point_px, {});
  a.paper = altitude::estimateDisparity(a.field, params.principal_point_px, {.model = altitude::DisparityModel::paper});
  return a;
}

struct Place {
  const char* name;
  cv::Point origin;  ///< of the current frame in the scale-0.5 photo
};
const std::vector<Place> kPlaces = {{"aerial_island_town_1.jpg", {1200, 500}},
                                    {"aerial_farm_road_nir_1.jpg", {600, 100}},
                                    {"aerial_construction_roads_1.jpg", {60, 800}}};

TEST(MotionField, InterlacedVerticalAndHorizontalMotionGiveTheSameDisparity) {
  // 10 frame pixels straight ahead (ground toward the image bottom: v = -10, 5 field rows),
  // and 10 frame pixels sideways (u = +10: track 0 degrees).
  constexpr int kShift = 10;
  for (const Place& place : kPlaces) {
    for (FieldParity parity : {FieldParity::top, FieldParity::bottom}) {
      MotionParams params;
      params.field = {true, parity};
      ASSERT_EQ(params.search().range_y, 16);  // 32 frame px = 16 field rows
      const Along vert = analyseFrames(framesMovedBy(place.name, place.origin, 0, -kShift), params);
      const Along horiz = analyseFrames(framesMovedBy(place.name, place.origin, kShift, 0), params);
      for (const auto& [what, a, track] : {std::tuple{"vertical", &vert, 90.0}, std::tuple{"horizontal", &horiz, 0.0}}) {
        SCOPED_TRACE(std::string(place.name) + (parity == FieldParity::top ? " top " : " bottom ") + what);
        const DirectionResult& d = a->field.direction;
        std::printf("[ interlace ] %-32s %-6s %-10s dir %7.3f valid %d (%d sectors, %3d vectors): along median %.4f,"
                    " plane %.4f, paper %.4f px\n",
                    place.name, parity == FieldParity::top ? "top" : "bottom", what, d.direction_deg, d.valid,
                    d.valid_sectors, d.direction_blocks, a->median_along_px, a->plane.disparity_px,
                    a->paper.disparity_px);
        ASSERT_GE(a->field.trusted_blocks, 20);
        EXPECT_TRUE(d.valid);
        EXPECT_LT(std::abs(wrapDeg180(d.direction_deg - track)), 0.5);
        EXPECT_NEAR(a->median_along_px, kShift, 0.1);
        EXPECT_TRUE(a->plane.valid);
        EXPECT_NEAR(a->plane.disparity_px, kShift, 0.1);
        EXPECT_NEAR(a->paper.disparity_px, kShift, 0.1);
        for (const BlockMotion& b : a->field.blocks) {
          // Block centres are frame pixels: field row r is frame row 2 r + parity.
          EXPECT_DOUBLE_EQ(b.centre_px.y, (b.tile.y + 15.5) * 2.0 + (parity == FieldParity::bottom ? 1.0 : 0.0));
          EXPECT_DOUBLE_EQ(b.centre_px.x, b.tile.x + 15.5);
          if (b.status != BlockStatus::trusted) continue;
          // Whole-pixel motion: the integer match is exact, in field rows for v.
          EXPECT_EQ(b.match.dx, track == 0.0 ? kShift : 0);
          EXPECT_EQ(b.match.dy, track == 0.0 ? 0 : -kShift / 2);
        }
      }
    }
  }
}

TEST(MotionField, ProgressiveFramesKeepFramePixels) {
  MotionParams params;
  params.field.interlaced = false;
  ASSERT_EQ(params.search().range_y, 32);
  const Place& place = kPlaces[0];
  const Frames f = framesMovedBy(place.name, place.origin, 0, -10);
  const Along a = analyseFrames(f, params);
  ASSERT_EQ(a.field.blocks.size(), 300U);  // 15 x 20 tiles on the full frame
  EXPECT_TRUE(a.field.direction.valid);
  EXPECT_NEAR(a.field.direction.direction_deg, 90.0, 0.5);
  EXPECT_NEAR(a.median_along_px, 10.0, 0.05);
  EXPECT_NEAR(a.plane.disparity_px, 10.0, 0.05);
}

TEST(MotionField, CountsAndStatusesAreConsistent) {
  // Integer motion (7, -12) without sub-pixel refinement: every trusted vector is exactly the
  // shift, and the counts agree with the per-block statuses.
  MotionParams params;
  params.field.interlaced = false;
  params.subpixel = false;
  const Place& place = kPlaces[0];
  cv::Mat prev, cur;
  const Frames f = framesMovedBy(place.name, place.origin, 7, -12);
  extractField(f.previous, params.field, prev);
  extractField(f.current, params.field, cur);
  MotionAnalyser analyser(params);
  const MotionField& mf = analyser.analyse(prev, cur);
  int features = 0, trusted = 0;
  for (const BlockMotion& b : mf.blocks) {
    features += b.tile.feature ? 1 : 0;
    if (!b.tile.feature) {
      EXPECT_EQ(b.status, BlockStatus::featureless);
    }
    if (b.status != BlockStatus::trusted) {
      EXPECT_FALSE(b.direction_vector);
      continue;
    }
    ++trusted;
    EXPECT_EQ(b.u_px, 7.0);
    EXPECT_EQ(b.v_px, -12.0);
  }
  EXPECT_EQ(mf.feature_blocks, features);
  EXPECT_EQ(mf.trusted_blocks, trusted);
  EXPECT_GE(trusted, 200);
}

// Fails through the direction bug (see test_direction.cpp, ClusterInsideOneBinIsFound):
// with `down.subpixel: false` every vector of a clean pair has the same angle, here
// atan2(12, 7) = 59.74 degrees, and no vector falls within 2 degrees of theta_max = 57.5.
TEST(MotionField, IntegerMotionWithoutSubpixelHasAValidDirection) {
  MotionParams params;
  params.field.interlaced = false;
  params.subpixel = false;
  const Place& place = kPlaces[0];
  const Along a = analyseFrames(framesMovedBy(place.name, place.origin, 7, -12), params);
  EXPECT_TRUE(a.field.direction.valid);
  EXPECT_NEAR(a.field.direction.direction_deg, vectorAngleDeg(7.0, -12.0), 1e-9);
  EXPECT_EQ(a.field.direction.direction_blocks, a.field.trusted_blocks);
}

TEST(MotionField, EachSubpixelFitRefinesBothAxes) {
  // Progressive frames of a real photo moved by exact thirds of a pixel (band-limited, sigma
  // 0.8 px): the configured fit must refine u and v, each from its own axis.
  using monoalt::test::vision::quantileOf;
  const monoalt::test::vision::SubpixelSource town("aerial_island_town_1.jpg", {1700, 600, 2040, 1560}, 3, 0.8);
  const std::vector<cv::Point> shifts = {{-7, 0}, {0, 5}, {4, -11}};  // source px; truth = -shift / 3
  struct Fit {
    const char* name;
    SubpixelFit fit;
    double max_median_px;
  };
  std::map<std::string, double> medians;
  for (const Fit& fit : {Fit{"equiangular", SubpixelFit::equiangular, 0.06}, Fit{"parabola", SubpixelFit::parabola, 0.2},
                         Fit{"lucas_kanade", SubpixelFit::lucas_kanade, 0.03}}) {
    MotionParams params;
    params.field.interlaced = false;
    params.search_x_px = params.search_y_px = 16;  // the motion is under 4 px
    params.subpixel_fit = fit.fit;
    MotionAnalyser analyser(params);
    std::vector<double> err;
    for (const cv::Point sh : shifts) {
      const auto pair = town.pair(60, 60, 640, 480, sh.x, sh.y);
      const MotionField& mf = analyser.analyse(pair.previous, pair.current);
      ASSERT_GE(mf.trusted_blocks, 200);
      for (const BlockMotion& b : mf.blocks) {
        if (b.status != BlockStatus::trusted) continue;
        err.push_back(std::abs(b.u_px - pair.dx));
        err.push_back(std::abs(b.v_px - pair.dy));
      }
    }
    medians[fit.name] = median(err);
    std::printf("[ pipeline ] %-12s |err| median %.4f p90 %.4f px\n", fit.name, median(err), quantileOf(err, 0.9));
    EXPECT_LT(median(err), fit.max_median_px) << fit.name;
  }
  EXPECT_GT(medians["parabola"], medians["equiangular"]);
  // Without refinement the error is the rounding to whole pixels: a third of a pixel here.
  MotionParams whole;
  whole.field.interlaced = false;
  whole.search_x_px = whole.search_y_px = 16;
  whole.subpixel = false;
  MotionAnalyser analyser(whole);
  const auto pair = town.pair(60, 60, 640, 480, -7, 5);
  for (const BlockMotion& b : analyser.analyse(pair.previous, pair.current).blocks) {
    if (b.status != BlockStatus::trusted) continue;
    EXPECT_EQ(b.u_px, std::round(b.u_px));
    EXPECT_NEAR(std::abs(b.u_px - pair.dx), 1.0 / 3.0, 1e-9);
  }
}

TEST(MotionField, NoisyTexturelessGroundGivesNoDirection) {
  // Calm water or fresh tarmac seen through an analogue camera: a flat level and independent
  // sensor noise in each frame. Whatever the feature rule makes of the noise, its matches are
  // noise against noise and must not yield a direction.
  for (double sigma : {2.0, 4.0, 8.0}) {
    const cv::Mat flat(480, 640, CV_8UC1, cv::Scalar::all(90));
    const Frames f{withNoise(flat, sigma, 501), withNoise(flat, sigma, 502)};
    MotionParams params;
    const Along a = analyseFrames(f, params);
    std::printf("[ noise ] sigma %.0f: %d feature blocks, %d trusted, %d direction vectors, %d sectors\n", sigma,
                a.field.feature_blocks, a.field.trusted_blocks, a.field.direction.direction_blocks,
                a.field.direction.valid_sectors);
    EXPECT_FALSE(a.field.direction.valid) << "sigma " << sigma;
    EXPECT_LE(a.field.trusted_blocks, 14) << "sigma " << sigma;  // at most 10% of the 140 blocks
  }
}

/// Every field of every block, compared exactly (doubles bit for bit).
void expectSameField(const MotionField& a, const MotionField& b) {
  ASSERT_EQ(a.blocks.size(), b.blocks.size());
  EXPECT_EQ(a.feature_blocks, b.feature_blocks);
  EXPECT_EQ(a.trusted_blocks, b.trusted_blocks);
  EXPECT_EQ(a.sobel_threshold, b.sobel_threshold);
  EXPECT_EQ(a.direction.valid, b.direction.valid);
  EXPECT_EQ(std::memcmp(&a.direction.direction_deg, &b.direction.direction_deg, sizeof(double)), 0);
  for (std::size_t i = 0; i < a.blocks.size(); ++i) {
    const BlockMotion& x = a.blocks[i];
    const BlockMotion& y = b.blocks[i];
    EXPECT_EQ(x.match, y.match) << "block " << i;
    EXPECT_EQ(x.status, y.status) << "block " << i;
    EXPECT_EQ(std::memcmp(&x.u_px, &y.u_px, sizeof(double)), 0) << "block " << i;
    EXPECT_EQ(std::memcmp(&x.v_px, &y.v_px, sizeof(double)), 0) << "block " << i;
    EXPECT_EQ(x.direction_vector, y.direction_vector) << "block " << i;
  }
}

// The blocks split between two threads (every other block on a second thread) give the same
// motion field, bit for bit, as one thread, pair after pair (the last pair's matches are hints).
TEST(MotionField, TwoThreadsGiveExactlyTheResultOfOne) {
  MotionParams params;
  params.field.interlaced = true;
  MotionAnalyser one(params), two(params);
  int parts_run = 0;
  two.setExecutor(2, [&](int parts, const std::function<void(int)>& work) {
    std::vector<std::thread> threads;
    for (int k = 1; k < parts; ++k) threads.emplace_back([&work, k] { work(k); });
    work(0);
    for (std::thread& t : threads) t.join();
    parts_run += parts;
  });
  const cv::Mat& bgr = aerialTexture("aerial_island_town_1.jpg", 0.5);
  cv::Mat previous, current;
  int trusted = 0;
  for (int k = 0; k < 4; ++k) {
    const cv::Mat frame = bgr(cv::Rect(400 + 8 * k, 200 + 7 * k, 640, 480)).clone();
    extractField(frame, params.field, current);
    if (k > 0) {
      const MotionField& a = one.analyse(previous, current);
      const MotionField& b = two.analyse(previous, current);
      expectSameField(a, b);
      trusted += a.trusted_blocks;
    }
    std::swap(previous, current);
  }
  EXPECT_GT(parts_run, 0);     // the executor did run the parts
  EXPECT_GT(trusted, 3 * 50);  // on textured ground: a real comparison, not of empty fields
}

TEST(MotionField, RejectsImagesOfDifferentSizes) {
  MotionAnalyser analyser(MotionParams{});
  EXPECT_THROW(analyser.analyse(cv::Mat(240, 640, CV_8UC1, cv::Scalar::all(0)), cv::Mat(240, 320, CV_8UC1, cv::Scalar::all(0))),
               std::invalid_argument);
}

}  // namespace
}  // namespace monoalt::vision
