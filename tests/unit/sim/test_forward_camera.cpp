// The forward camera renderer: the horizon line lies exactly where the attitude puts it, with the
// conventions of SPEC sections 2 and 4, each field at its own exposure time.
#include <gtest/gtest.h>

#include <cmath>

#include <opencv2/imgproc.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/sim/forward_camera.hpp"

namespace monoalt::sim {
namespace {


ForwardCameraSimulator uniformLineScene(double roll_deg, double pitch_deg, bool interlaced,
                                        double roll_rate_deg_s = 0.0) {
  // Uniform sky and ground: every pixel's grey level is its area below the line, nothing else.
  const cv::Mat sky(300, 400, CV_8UC3, cv::Scalar(200, 200, 200));
  const cv::Mat ground(300, 300, CV_8UC3, cv::Scalar(40, 40, 40));
  ForwardCameraParams cam;
  cam.blur_sigma_px = 0.0;
  cam.noise_sigma = 0.0;
  cam.interlaced = interlaced;
  cam.start_utc_s = 100.0;
  AttitudeProfile a;
  a.start_utc_s = 100.0;
  a.roll_bias_deg = roll_deg;
  a.pitch_bias_deg = pitch_deg;
  // A slow sinusoid whose slope at t = start is roll_rate: roll(t) ~ bias + rate * (t - start).
  if (roll_rate_deg_s != 0.0) a.roll = {{roll_rate_deg_s * 1000.0 / (2.0 * core::kPi), 1000.0, 0.0}};
  return ForwardCameraSimulator(HorizonScene::line, sky, ground, cam, a);
}

/// Row (sub-pixel) where column x crosses from sky to ground, from the grey levels' area fractions.
double crossingRow(const cv::Mat& img, int x) {
  double ground_area = 0.0;
  for (int y = 0; y < img.rows; ++y) ground_area += (200.0 - img.at<cv::Vec3b>(y, x)[0]) / 160.0;
  // Column pixels are unit intervals [y - 0.5, y + 0.5]; the ground fills the bottom of the column.
  return (img.rows - 0.5) - ground_area;
}

double expectedRow(double roll_deg, double offset_px, double x) {
  const double r = roll_deg * core::kDegToRad;
  return 239.5 + (offset_px - (x - 319.5) * std::sin(r)) / std::cos(r);
}

TEST(ForwardCamera, LevelLineSitsAtFTanPitchBelowTheCentre) {
  const ForwardCameraSimulator sim = uniformLineScene(0.0, 3.0, false);
  const double offset = 500.0 * std::tan(3.0 * core::kDegToRad);  // nose up: horizon below the centre
  EXPECT_NEAR(sim.truth(0).horizon_offset_true_px, offset, 1e-9);
  EXPECT_NEAR(sim.truth(0).roll_true_deg, 0.0, 1e-12);
  const cv::Mat img = sim.renderAt(sim.frameUtc(0));
  for (int x : {0, 100, 320, 639}) EXPECT_NEAR(crossingRow(img, x), 239.5 + offset, 0.02) << x;
}

TEST(ForwardCamera, PositiveRollPutsTheHorizonsRightEndHigher) {
  for (const double roll : {-40.0, -12.5, 7.0, 30.0}) {
    const ForwardCameraSimulator sim = uniformLineScene(roll, -2.0, false);
    const double offset = sim.truth(0).horizon_offset_true_px;
    EXPECT_LT(offset, 0.0);  // nose down: above the centre
    const cv::Mat img = sim.renderAt(sim.frameUtc(0));
    const double left = crossingRow(img, 200), right = crossingRow(img, 440);
    if (roll > 0) {
      EXPECT_LT(right, left) << roll;
    } else {
      EXPECT_GT(right, left) << roll;
    }
    // Box-filtered anti-aliasing: the edge is where the geometry says, to 8-bit rounding.
    for (int x : {120, 320, 520}) EXPECT_NEAR(crossingRow(img, x), expectedRow(roll, offset, x), 0.02) << roll;
  }
}

TEST(ForwardCamera, YawPansTheDistantSceneAlongTheHorizon) {
  // Both cameras sit on one body: a yaw the downward camera sees, the forward one sees too. Nose
  // right by 1 degree moves the distant scene f tan(1 deg) = 8.7 px to the left.
  cv::Mat photo(900, 1200, CV_8UC3);
  cv::RNG rng(5);
  cv::Mat grey(90, 120, CV_8UC1);
  rng.fill(grey, cv::RNG::UNIFORM, 0, 255);
  cv::Mat big;
  cv::resize(grey, big, photo.size(), 0, 0, cv::INTER_CUBIC);
  cv::cvtColor(big, photo, cv::COLOR_GRAY2BGR);
  ForwardCameraParams cam;
  cam.blur_sigma_px = 0.0;
  cam.noise_sigma = 0.0;
  cam.interlaced = false;
  AttitudeProfile level, turned;
  level.start_utc_s = turned.start_utc_s = cam.start_utc_s;
  turned.yaw_bias_deg = 1.0;
  const ForwardCameraSimulator a(HorizonScene::photo, photo, cv::Mat(), cam, level);
  const ForwardCameraSimulator b(HorizonScene::photo, photo, cv::Mat(), cam, turned);
  cv::Mat ga, gb;
  cv::cvtColor(a.renderAt(a.frameUtc(0)), ga, cv::COLOR_BGR2GRAY);
  cv::cvtColor(b.renderAt(b.frameUtc(0)), gb, cv::COLOR_BGR2GRAY);
  ga.convertTo(ga, CV_64F);
  gb.convertTo(gb, CV_64F);
  const cv::Point2d shift = cv::phaseCorrelate(ga, gb);
  EXPECT_NEAR(shift.x, -500.0 * std::tan(1.0 * core::kDegToRad), 0.1);
  EXPECT_NEAR(shift.y, 0.0, 0.1);
  EXPECT_EQ(b.truth(0).roll_true_deg, 0.0);  // a level horizon stays where it was
}

TEST(ForwardCamera, EachFieldIsRenderedAtItsOwnExposureTime) {
  // 30 deg/s of roll: 0.5 degree between the fields, the right end of the line moves visibly.
  const ForwardCameraSimulator sim = uniformLineScene(10.0, 0.0, true, 30.0);
  const cv::Mat frame = sim.renderFrame(0);
  const cv::Mat top = sim.renderAt(sim.frameUtc(0));
  const cv::Mat bottom = sim.renderAt(sim.frameUtc(0) + core::kNtscFieldPeriod_s);
  for (int y = 0; y < frame.rows; ++y) {
    const cv::Mat& expected = y % 2 == 0 ? top : bottom;
    ASSERT_EQ(cv::norm(frame.row(y), expected.row(y), cv::NORM_INF), 0.0) << "row " << y;
  }
  EXPECT_GT(cv::norm(top, bottom, cv::NORM_INF), 0.0);
  EXPECT_NEAR(sim.truth(0).roll_true_deg, 10.0, 1e-9);
  EXPECT_NEAR(sim.truth(1).roll_true_deg, 10.0 + 30.0 / sim.camera().frame_rate_hz, 1e-3);
}

TEST(ForwardCamera, AttitudeProfileIsSeededAndBounded) {
  const AttitudeProfile a = makeAttitudeProfile(0.0, 15.0, 8.0, 1.5, 11.0, 4);
  const AttitudeProfile b = makeAttitudeProfile(0.0, 15.0, 8.0, 1.5, 11.0, 4);
  const AttitudeProfile c = makeAttitudeProfile(0.0, 15.0, 8.0, 1.5, 11.0, 5);
  double max_roll = 0.0, max_pitch = 0.0, differs = 0.0;
  for (double t = 0.0; t < 30.0; t += 0.05) {
    EXPECT_EQ(a.rollAt(t), b.rollAt(t));
    max_roll = std::max(max_roll, std::abs(a.rollAt(t)));
    max_pitch = std::max(max_pitch, std::abs(a.pitchAt(t)));
    differs = std::max(differs, std::abs(a.rollAt(t) - c.rollAt(t)));
  }
  EXPECT_LE(max_roll, 1.2 * 15.0 + 1e-9);
  EXPECT_GT(max_roll, 14.0);
  EXPECT_LE(max_pitch, 1.2 * 1.5 + 1e-9);
  EXPECT_GT(differs, 0.1);  // another seed, another gust phase
}

TEST(ForwardCamera, RejectsUnusableImages) {
  EXPECT_THROW(ForwardCameraSimulator(HorizonScene::photo, cv::Mat(), cv::Mat(), {}, {}), std::invalid_argument);
  const cv::Mat photo(100, 100, CV_8UC3, cv::Scalar::all(90));
  EXPECT_THROW(ForwardCameraSimulator(HorizonScene::line, photo, cv::Mat(), {}, {}), std::invalid_argument);
  EXPECT_NO_THROW(ForwardCameraSimulator(HorizonScene::photo, photo, cv::Mat(), {}, {}));
}

}  // namespace
}  // namespace monoalt::sim
