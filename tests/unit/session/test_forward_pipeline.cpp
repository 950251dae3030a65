// ForwardPipeline: a field of each forward frame, in colour whatever the camera's pixel format,
// stamped at that field's exposure time.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/session/forward_pipeline.hpp"
#include "monoalt/sim/forward_camera.hpp"

namespace monoalt::session {
namespace {

/// BGR to YUYV 4:2:2 as a capture card delivers it (BT.601, studio swing), for the test's input.
cv::Mat toYuyv(const cv::Mat& bgr) {
  cv::Mat out(bgr.rows, bgr.cols, CV_8UC2);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x + 1 < bgr.cols; x += 2) {
      double u = 0, v = 0;
      for (int k = 0; k < 2; ++k) {
        const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x + k);
        const double r = p[2], g = p[1], b = p[0];
        const double luma = 16 + 0.257 * r + 0.504 * g + 0.098 * b;
        u += 128 - 0.148 * r - 0.291 * g + 0.439 * b;
        v += 128 + 0.439 * r - 0.368 * g - 0.071 * b;
        out.at<cv::Vec2b>(y, x + k)[0] = cv::saturate_cast<uchar>(luma);
      }
      out.at<cv::Vec2b>(y, x)[1] = cv::saturate_cast<uchar>(u / 2);
      out.at<cv::Vec2b>(y, x + 1)[1] = cv::saturate_cast<uchar>(v / 2);
    }
  }
  return out;
}

TEST(ForwardPipeline, YuyvFramesAreMeasuredInColourLikeBgr) {
  const cv::Mat photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_sea_island_1.jpg");
  ASSERT_FALSE(photo.empty());
  sim::ForwardCameraParams cam;
  cam.interlaced = false;
  cam.noise_sigma = 0.0;
  SessionSettings settings;
  settings.skyline_gate.confirm_frames = 1;  // single frames here; persistence is tested below
  settings.finalise();
  for (const double roll : {-25.0, 0.0, 12.0, 35.0}) {
    ForwardPipeline pipeline(settings);  // one per view: a jump of the roll is off the track
    sim::AttitudeProfile a;
    a.roll_bias_deg = roll;
    const sim::ForwardCameraSimulator sim(sim::HorizonScene::photo, photo, {}, cam, a);
    const cv::Mat bgr = sim.renderAt(0.0);
    const SkylineSample from_bgr = pipeline.process({100.0, 0, bgr});
    const SkylineSample from_yuyv = pipeline.process({100.0, 0, toYuyv(bgr)});
    ASSERT_TRUE(from_bgr.result.valid) << roll;
    EXPECT_TRUE(from_yuyv.result.valid) << roll << " " << vision::skylineStatusName(from_yuyv.result.status);
    EXPECT_NEAR(from_yuyv.result.roll_deg, from_bgr.result.roll_deg, 0.5) << roll;
    EXPECT_NEAR(from_yuyv.result.horizon_offset_px, from_bgr.result.horizon_offset_px, 3.0) << roll;
  }
}

/// Frames of a line scene whose horizon follows `offset_px(k)` at a fixed roll.
std::vector<SkylineSample> runLine(double roll_deg, double pitch_rate_deg_s, int frames) {
  const cv::Mat sky = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_sea_island_1.jpg");
  const cv::Mat ground = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  sim::ForwardCameraParams cam;
  cam.start_utc_s = 0.0;
  sim::AttitudeProfile a;
  a.roll_bias_deg = roll_deg;
  // A slow sinusoid whose slope at t = 0 is the pitch rate.
  if (pitch_rate_deg_s != 0.0) a.pitch = {{pitch_rate_deg_s * 1000.0 / (2.0 * core::kPi), 1000.0, 0.0}};
  const sim::ForwardCameraSimulator sim(sim::HorizonScene::line, sky, ground, cam, a);
  SessionSettings settings;
  settings.finalise();
  ForwardPipeline pipeline(settings);
  std::vector<SkylineSample> out;
  for (int k = 0; k < frames; ++k) out.push_back(pipeline.process({sim.frameUtc(k), k, sim.renderFrame(k)}));
  return out;
}

TEST(ForwardPipeline, AHorizonCountsOnceItHasPersistedThreeFrames) {
  const std::vector<SkylineSample> steady = runLine(10.0, 0.0, 6);
  EXPECT_FALSE(steady[0].result.valid);
  EXPECT_TRUE(steady[0].unconfirmed);
  EXPECT_FALSE(steady[1].result.valid);
  for (std::size_t k = 2; k < steady.size(); ++k) {
    EXPECT_TRUE(steady[k].result.valid) << k;
    EXPECT_NEAR(steady[k].result.roll_deg, 10.0, 0.1);
  }
  // A line beyond the flight envelope, or one that sweeps 10 px a frame (35 deg/s of pitch at
  // f = 500 px, the speed of ground texture, not of a horizon), never counts.
  for (const SkylineSample& s : runLine(66.0, 0.0, 5)) EXPECT_FALSE(s.result.valid);
  for (const SkylineSample& s : runLine(5.0, 34.0, 6)) EXPECT_FALSE(s.result.valid) << s.result.horizon_offset_px;
}

// Once confirmed, the horizon is tracked (carried on by the gyro): a line that jumps off it is
// refused and the horizon counts again at once; a track lost for longer than
// forward.track_lost_frames is acquired afresh (three in a row).
TEST(ForwardPipeline, ALineOffTheTrackedHorizonIsRefusedAndALostOneReacquired) {
  const cv::Mat sky = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_sea_island_1.jpg");
  const cv::Mat ground = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  ASSERT_FALSE(sky.empty());
  ASSERT_FALSE(ground.empty());
  sim::ForwardCameraParams cam;
  cam.start_utc_s = 0.0;
  sim::AttitudeProfile level, lower;
  level.roll_bias_deg = lower.roll_bias_deg = 10.0;
  lower.pitch_bias_deg = std::atan(40.0 / cam.focal_length_px) * core::kRadToDeg;  // the line 40 px lower
  const sim::ForwardCameraSimulator view(sim::HorizonScene::line, sky, ground, cam, level);
  const sim::ForwardCameraSimulator moved(sim::HorizonScene::line, sky, ground, cam, lower);
  SessionSettings settings;
  settings.finalise();
  ForwardPipeline pipeline(settings);
  const double t = 10.0 * core::kPi / 180.0;
  std::vector<SkylineSample> out;
  for (int k = 0; k < 60; ++k) {
    cv::Mat frame = view.renderFrame(k);
    if (k >= 10 && k < 14) {
      // Sky painted over the ground down to a line 40 px below the horizon: the same view,
      // another boundary (what a field edge under a hazy horizon does to the detector).
      const cv::Mat other = moved.renderFrame(k);
      for (int y = 0; y < frame.rows; ++y) {
        for (int x = 0; x < frame.cols; ++x) {
          const double d = (x - 319.5) * std::sin(t) + (y - 239.5) * std::cos(t);
          if (d > -2.0 && d < 39.0) frame.at<cv::Vec3b>(y, x) = other.at<cv::Vec3b>(y - 60 > 0 ? y - 60 : y, x);
        }
      }
    }
    if (k >= 20 && k < 40) frame.setTo(cv::Scalar::all(128));  // the view lost (fog, a covered lens)
    out.push_back(pipeline.process({view.frameUtc(k), k, frame}));
  }
  for (int k = 2; k < 10; ++k) EXPECT_TRUE(out[k].result.valid) << k;
  int refused = 0;
  for (int k = 10; k < 14; ++k) {
    EXPECT_FALSE(out[k].result.valid) << k << " offset " << out[k].result.horizon_offset_px;
    refused += out[k].off_track ? 1 : 0;
  }
  EXPECT_GE(refused, 3) << "the lower line was found and refused as off the track";
  for (int k = 14; k < 20; ++k) {
    EXPECT_TRUE(out[k].result.valid) << k << " " << skylineReason(out[k]);
    EXPECT_NEAR(out[k].result.roll_deg, 10.0, 0.2) << k;
  }
  // 20 fields without a line: the track is dropped after 15; the horizon must persist anew.
  EXPECT_FALSE(out[40].result.valid);
  EXPECT_TRUE(out[40].unconfirmed);
  EXPECT_FALSE(out[41].result.valid);
  for (int k = 42; k < 60; ++k) EXPECT_TRUE(out[k].result.valid) << k << " " << skylineReason(out[k]);
  EXPECT_STREQ(skylineReason(out[12]), "off_track");
  EXPECT_STREQ(skylineReason(out[5]), "ok");
}

TEST(ForwardPipeline, StampsTheFieldItMeasured) {
  SessionSettings settings;
  settings.finalise();
  EXPECT_EQ(ForwardPipeline(settings).fieldTime(10.0), 10.0);
  settings.forward.field = vision::FieldParity::bottom;
  EXPECT_NEAR(ForwardPipeline(settings).fieldTime(10.0), 10.0 + core::kNtscFieldPeriod_s, 1e-12);
  EXPECT_EQ(ForwardPipeline(settings).params().row_offset_px, 1.0);
  settings.forward.interlaced = false;
  EXPECT_EQ(ForwardPipeline(settings).fieldTime(10.0), 10.0);
  EXPECT_EQ(ForwardPipeline(settings).params().row_scale, 1);
}

TEST(ForwardPipeline, SkylineAttitudeIsRollAndPitchFromTheOffset) {
  SkylineSample s;
  s.field_utc_s = 5.0;
  s.result.valid = true;
  s.result.roll_deg = 3.0;
  s.result.horizon_offset_px = 500.0 * std::tan(2.0 * core::kPi / 180.0);  // nose up 2 deg
  const auto fix = skylineAttitude(s, 500.0);
  ASSERT_TRUE(fix.has_value());
  EXPECT_EQ(fix->utc_s, 5.0);
  EXPECT_EQ(fix->roll_deg, 3.0);
  EXPECT_NEAR(fix->pitch_deg, 2.0, 1e-12);
  s.result.valid = false;
  EXPECT_FALSE(skylineAttitude(s, 500.0).has_value());
}

}  // namespace
}  // namespace monoalt::session
