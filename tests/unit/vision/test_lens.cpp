// Lens undistortion of the motion field (SPEC section 6): the point model against OpenCV's
// calib3d, and a barrel-distorted field of block vectors that gives the true disparity only
// once its centres and matches are undistorted.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/calib3d.hpp>

#include "monoalt/altitude/disparity.hpp"
#include "monoalt/vision/lens.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::vision {
namespace {

// A wide NTSC board camera: the image corners are moved ~30 px inward.
LensModel barrelLens() {
  LensModel lens;
  lens.fx_px = 560.0;
  lens.fy_px = 565.0;
  lens.cx_px = 324.0;
  lens.cy_px = 236.5;
  lens.dist = {-0.32, 0.11, 0.0008, -0.0005, -0.015};
  return lens;
}

TEST(Lens, MatchesOpenCvBothWays) {
  const LensModel lens = barrelLens();
  const cv::Mat k = (cv::Mat_<double>(3, 3) << lens.fx_px, 0, lens.cx_px, 0, lens.fy_px, lens.cy_px, 0, 0, 1);
  const std::vector<double> d(lens.dist.begin(), lens.dist.end());
  std::vector<cv::Point2d> image;
  for (int y = 0; y <= 480; y += 48) {
    for (int x = 0; x <= 640; x += 64) image.emplace_back(x - 0.5, y - 0.5);
  }
  std::vector<cv::Point2d> cv_pinhole;
  cv::undistortPoints(image, cv_pinhole, k, d, cv::noArray(), k,
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 200, 1e-15));
  for (std::size_t i = 0; i < image.size(); ++i) {
    const cv::Point2d p = lens.undistort(image[i]);
    EXPECT_NEAR(p.x, cv_pinhole[i].x, 1e-6) << image[i];
    EXPECT_NEAR(p.y, cv_pinhole[i].y, 1e-6) << image[i];
    // And back: the forward model is OpenCV's projection.
    std::vector<cv::Point3d> ray{{(p.x - lens.cx_px) / lens.fx_px, (p.y - lens.cy_px) / lens.fy_px, 1.0}};
    std::vector<cv::Point2d> projected;
    cv::projectPoints(ray, cv::Vec3d(), cv::Vec3d(), k, d, projected);
    EXPECT_NEAR(lens.distort(p).x, projected[0].x, 1e-9);
    EXPECT_NEAR(lens.distort(p).y, projected[0].y, 1e-9);
    EXPECT_NEAR(lens.distort(p).x, image[i].x, 1e-8);
    EXPECT_NEAR(lens.distort(p).y, image[i].y, 1e-8);
  }
  // The corners really are moved: this is not a test of a lens that does nothing.
  EXPECT_GT(cv::norm(lens.undistort({-0.5, -0.5}) - cv::Point2d(-0.5, -0.5)), 25.0);
}

/// Flat ground under a level camera flying straight ahead: every ground point moves by the same
/// (0, -d) in pinhole pixels. The blocks sit on the pipeline's grid of the distorted image, so
/// their vectors are what that lens makes of the uniform motion.
MotionField distortedField(const LensModel& lens, double d_px) {
  MotionField f;
  for (int by = 0; by < 7; ++by) {
    for (int bx = 0; bx < 20; ++bx) {
      BlockMotion b;
      b.tile = {bx * 32, by * 32, 100, true};
      b.centre_px = {bx * 32 + 15.5, (by * 32 + 15.5) * 2.0};
      b.status = BlockStatus::trusted;
      const cv::Point2d match = lens.distort(lens.undistort(b.centre_px) + cv::Point2d(0.0, -d_px));
      b.u_px = match.x - b.centre_px.x;
      b.v_px = match.y - b.centre_px.y;
      f.blocks.push_back(b);
    }
  }
  f.trusted_blocks = f.feature_blocks = static_cast<int>(f.blocks.size());
  return f;
}

/// What MotionAnalyser does after the matching: the direction, then the disparity.
altitude::DisparityResult disparityOf(MotionField& f, cv::Point2d principal_point_px,
                                      altitude::DisparityModel model) {
  std::vector<MotionVector> vectors;
  for (const BlockMotion& b : f.blocks) vectors.push_back({b.u_px, b.v_px, b.centre_px});
  findDirection(vectors, principal_point_px, DirectionParams{}, f.direction);
  for (std::size_t i = 0; i < f.blocks.size(); ++i) f.blocks[i].direction_vector = f.direction.is_direction_vector[i];
  altitude::DisparityParams params;
  params.model = model;
  if (!f.direction.valid) return {};
  return altitude::estimateDisparity(f, principal_point_px, params);
}

TEST(Lens, UndistortedVectorsGiveTheTrueDisparity) {
  const LensModel lens = barrelLens();
  const double d_px = 12.0;
  const cv::Point2d pp{lens.cx_px, lens.cy_px};
  for (const auto model :
       {altitude::DisparityModel::quadratic, altitude::DisparityModel::plane, altitude::DisparityModel::paper}) {
    MotionField raw = distortedField(lens, d_px);
    MotionField corrected = raw;
    undistortMotion(corrected, lens);
    for (const BlockMotion& b : corrected.blocks) {
      ASSERT_NEAR(b.u_px, 0.0, 1e-9);
      ASSERT_NEAR(b.v_px, -d_px, 1e-9);
    }
    const altitude::DisparityResult good = disparityOf(corrected, pp, model);
    ASSERT_TRUE(corrected.direction.valid);
    EXPECT_EQ(corrected.direction.direction_blocks, 140);
    ASSERT_TRUE(good.valid);
    EXPECT_NEAR(good.disparity_px, d_px, 1e-6 * d_px) << static_cast<int>(model);
    // Without the correction the vectors fan out (the direction keeps only a part of them) and
    // shrink toward the edges: the plane and the paper's quantile are wrong by percents. The
    // quadratic fit, evaluated at the centre where the lens's scale is 1, is nearly right on this
    // level, flat case (0.06 %), but it too sees only the direction vectors that survive.
    const altitude::DisparityResult bad = disparityOf(raw, pp, model);
    const double error = bad.valid ? std::abs(bad.disparity_px / d_px - 1.0) : 1.0;
    std::cerr << "model " << static_cast<int>(model) << ": without undistortion "
              << (bad.valid ? std::to_string(bad.disparity_px) : std::string("no disparity")) << " px, "
              << raw.direction.direction_blocks << " direction vectors of 140 (true " << d_px << " px)\n";
    EXPECT_LT(raw.direction.direction_blocks, 100);
    if (model != altitude::DisparityModel::quadratic) {
      EXPECT_GT(error, 0.03) << static_cast<int>(model);
    }
  }
}

TEST(Lens, NoDistortionTouchesNothing) {
  LensModel lens = barrelLens();
  lens.dist = {};
  EXPECT_FALSE(lens.distorted());
  MotionField f = distortedField(barrelLens(), 9.0);
  const MotionField before = f;
  undistortMotion(f, lens);
  for (std::size_t i = 0; i < f.blocks.size(); ++i) {
    EXPECT_EQ(f.blocks[i].centre_px, before.blocks[i].centre_px);
    EXPECT_EQ(f.blocks[i].u_px, before.blocks[i].u_px);
    EXPECT_EQ(f.blocks[i].v_px, before.blocks[i].v_px);
  }
}

}  // namespace
}  // namespace monoalt::vision
