// Attitude compensation (issue 6): the rotation homography against the simulator's independent
// geometry, a pure rotation leaving no residual motion, the skyline attitude smoothing, and the
// tilted-camera altitude geometry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/sim/flight.hpp"
#include "monoalt/vision/attitude.hpp"
#include "monoalt/vision/field.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::vision {
namespace {


const cv::Mat& farm() {
  static const cv::Mat img = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  return img;
}

/// A hovering aircraft (no translation) whose attitude changes linearly with time.
sim::FlightSimulator hovering(double roll_rate, double pitch_rate, double yaw_rate, double roll0 = 2.0,
                              double pitch0 = -1.0) {
  sim::FlightParams f;
  f.speed_mps = 0.0;
  f.speed_wobble_mps = 0.0;
  f.duration_s = 0.2;
  f.ground_sample_m = 0.5 * f.altitude_m / 800.0;
  f.attitude.start_utc_s = f.start_utc_s;
  f.attitude.roll_bias_deg = roll0;
  f.attitude.pitch_bias_deg = pitch0;
  // Slow sinusoids whose slope at the start is the rate: linear over the 0.2 s flown.
  auto ramp = [](double rate) { return std::vector<sim::Sinusoid>{{rate * 1000.0 / (2.0 * core::kPi), 1000.0, 0.0}}; };
  if (roll_rate != 0.0) f.attitude.roll = ramp(roll_rate);
  if (pitch_rate != 0.0) f.attitude.pitch = ramp(pitch_rate);
  if (yaw_rate != 0.0) f.attitude.yaw = ramp(yaw_rate);
  sim::CameraParams cam;
  cam.noise_sigma = 1.0;
  return sim::FlightSimulator(farm(), {}, cam, f, {});
}

TEST(RotatePixel, AgreesWithTheSimulatorsOwnGeometry) {
  // The simulator builds its rays from body axes in east-north-up; rotatePixel uses yaw-pitch-roll
  // matrices in north-east-down. Two implementations, one convention (SPEC section 2).
  ASSERT_FALSE(farm().empty());
  for (const auto& [r, p, y] : {std::tuple{6.0, 0.0, 0.0}, {0.0, -5.0, 0.0}, {0.0, 0.0, 3.0}, {4.0, 3.0, -2.0}}) {
    const sim::FlightSimulator sim = hovering(r, p, y);
    const sim::TruthRow t = sim.truth(1);
    const double dt = sim.frameUtc(1) - sim.frameUtc(0);
    const Attitude a0{2.0, -1.0, 0.0};
    const Attitude a1{2.0 + r * dt, -1.0 + p * dt, y * dt};
    const DownwardCamera cam{800.0, {319.5, 239.5}};
    // Where the previous frame saw what the centre sees now: the rotation's own image motion.
    const cv::Point2d seen = rotatePixel(a1, a0, {319.5, 239.5}, cam);
    EXPECT_NEAR(seen.x - 319.5, t.rotation_u_px, 2e-3) << r << " " << p << " " << y;
    EXPECT_NEAR(seen.y - 239.5, t.rotation_v_px, 2e-3) << r << " " << p << " " << y;
  }
  // Roll right moves the scene (and the nadir point) right; nose up moves it down the image.
  const DownwardCamera cam{800.0, {319.5, 239.5}};
  const cv::Point2d nadir_rolled = rotatePixel({0, 0, 0}, {5, 0, 0}, {319.5, 239.5}, cam);
  EXPECT_NEAR(nadir_rolled.x - 319.5, 800.0 * std::tan(5.0 * core::kPi / 180.0), 1e-6);
  const cv::Point2d nadir_pitched = rotatePixel({0, 0, 0}, {0, 4, 0}, {319.5, 239.5}, cam);
  EXPECT_NEAR(nadir_pitched.y - 239.5, 800.0 * std::tan(4.0 * core::kPi / 180.0), 1e-6);
}

struct PairMotion {
  MotionField field;
  double t0 = 0, t1 = 0;
};

PairMotion measure(const sim::FlightSimulator& sim) {
  MotionParams params;
  MotionAnalyser analyser(params);
  cv::Mat prev, cur;
  extractField(sim.renderFrame(0), params.field, prev);
  extractField(sim.renderFrame(1), params.field, cur);
  return {analyser.analyse(prev, cur), sim.frameUtc(0), sim.frameUtc(1)};
}

/// Mean vector of the trusted blocks: what a rotation left behind would shift.
cv::Point2d meanVector(const MotionField& f) {
  cv::Point2d sum(0, 0);
  int n = 0;
  for (const BlockMotion& b : f.blocks) {
    if (b.status != BlockStatus::trusted) continue;
    sum += cv::Point2d(b.u_px, b.v_px);
    ++n;
  }
  return n ? sum / n : cv::Point2d(1e9, 1e9);
}

double medianResidual(const MotionField& f) {
  std::vector<double> r;
  for (const BlockMotion& b : f.blocks) {
    if (b.status == BlockStatus::trusted) r.push_back(std::hypot(b.u_px, b.v_px));
  }
  std::sort(r.begin(), r.end());
  return r.empty() ? 1e9 : r[r.size() / 2];
}

/// The matcher's own floor: median |vector| of a hovering aircraft that does not turn (sensor noise).
double staticFloor() {
  static const double floor = medianResidual(measure(hovering(0.0, 0.0, 0.0)).field);
  return floor;
}

TEST(Compensation, PureRollBetweenTwoFieldsLeavesNoResidualMotion) {
  // 6 deg/s of roll, no translation: 0.2 degree between the frames, 2.8 px of apparent motion.
  const sim::FlightSimulator sim = hovering(6.0, 0.0, 0.0);
  PairMotion m = measure(sim);
  const double before = medianResidual(m.field);
  const double dt = m.t1 - m.t0;
  const Attitude a0{2.0, -1.0, 0.0}, a1{2.0 + 6.0 * dt, -1.0, 0.0};
  CompensationParams params;
  params.estimate_yaw = false;
  const CompensationResult c = compensateRotation(m.field, &a0, &a1, {800.0, {319.5, 239.5}}, {}, params);
  const double after = medianResidual(m.field);
  std::printf("pure roll: median |vector| %.3f px before, %.4f px after (%d vectors); static pair %.4f px\n",
              before, after, c.vectors, staticFloor());
  EXPECT_GT(before, 2.5);
  // Nothing is left but the matcher's noise floor (itself ~0.03 px with sensor noise sigma 1).
  EXPECT_LT(after, 1.25 * staticFloor());
  // What is left has no common shift: under 0.01 px, 0.1 % of the 9.8 px disparity at 30 m.
  EXPECT_LT(cv::norm(meanVector(m.field)), 0.01);
  EXPECT_GT(c.vectors, 100);
  EXPECT_NEAR(c.roll_change_deg, 6.0 * dt, 1e-12);
}

TEST(Compensation, YawIsFoundFromTheVectorsAlone) {
  // Roll and pitch known from the skyline, yaw (which the horizon cannot see) found from the curl.
  const sim::FlightSimulator sim = hovering(3.0, -2.0, 4.0);
  PairMotion m = measure(sim);
  const double dt = m.t1 - m.t0;
  const Attitude a0{2.0, -1.0, 0.0}, a1{2.0 + 3.0 * dt, -1.0 - 2.0 * dt, 0.0};
  // Hovering has no flight direction: give the estimator a slow forward drift to define one.
  for (BlockMotion& b : m.field.blocks) b.v_px -= 3.0;
  const CompensationResult c = compensateRotation(m.field, &a0, &a1, {800.0, {319.5, 239.5}}, {}, {});
  std::printf("yaw: %.5f deg found, %.5f deg true\n", c.yaw_change_deg, 4.0 * dt);
  EXPECT_NEAR(c.yaw_change_deg, 4.0 * dt, 0.004);
  for (BlockMotion& b : m.field.blocks) b.v_px += 3.0;
  EXPECT_LT(cv::norm(meanVector(m.field)), 0.01);
  // Turning about the optical axis also turns each 32 px block (0.13 degree: 0.04 px at its
  // corners), which a translation-only matcher cannot follow: a little more than the floor.
  EXPECT_LT(medianResidual(m.field), 1.6 * staticFloor());
}

TEST(Compensation, AGyroYawThatAgreesIsAveragedInAndOneThatDoesNotIsLeftOut) {
  // As above; the forward camera's visual gyro measures the same yaw change (one rigid body).
  const sim::FlightSimulator sim = hovering(3.0, -2.0, 4.0);
  const PairMotion m = measure(sim);
  const double dt = m.t1 - m.t0, truth = 4.0 * dt;
  const Attitude a0{2.0, -1.0, 0.0}, a1{2.0 + 3.0 * dt, -1.0 - 2.0 * dt, 0.0};
  const DownwardCamera cam{800.0, {319.5, 239.5}};
  const auto run = [&](const YawPrior* prior, int keep_vectors = 1 << 30) {
    MotionField f = m.field;
    int kept = 0;
    for (BlockMotion& b : f.blocks) {
      b.v_px -= 3.0;  // a slow forward drift defines the flight direction
      if (b.status == BlockStatus::trusted && ++kept > keep_vectors) b.status = BlockStatus::featureless;
    }
    return compensateRotation(f, &a0, &a1, cam, {}, {}, prior);
  };
  const CompensationResult alone = run(nullptr);
  ASSERT_TRUE(std::isfinite(alone.vector_yaw_deg));
  ASSERT_GT(alone.vector_yaw_sigma_deg, 0.0);
  EXPECT_EQ(alone.yaw_prior, CompensationResult::Prior::none);
  // The vectors' error is within a few of their own sigmas of the truth.
  EXPECT_LT(std::abs(alone.yaw_change_deg - truth), 4.0 * alone.vector_yaw_sigma_deg + 1e-4);

  // An agreeing gyro: the average lies between the two, weighted by inverse variance.
  const YawPrior good{truth, alone.vector_yaw_sigma_deg};
  const CompensationResult fused = run(&good);
  EXPECT_EQ(fused.yaw_prior, CompensationResult::Prior::fused);
  EXPECT_LE(std::abs(fused.yaw_change_deg - truth), std::abs(alone.yaw_change_deg - truth) + 1e-12);
  const double vv = fused.vector_yaw_sigma_deg * fused.vector_yaw_sigma_deg, gg = good.sigma_deg * good.sigma_deg;
  EXPECT_NEAR(fused.yaw_change_deg, (fused.vector_yaw_deg * gg + truth * vv) / (vv + gg), 1e-12);

  // A gyro that disagrees (a cloud drifting, a loose mount) is left out: exactly the vectors'.
  const YawPrior wrong{truth + 0.05, 0.002};
  const CompensationResult refused = run(&wrong);
  EXPECT_EQ(refused.yaw_prior, CompensationResult::Prior::refused);
  EXPECT_EQ(refused.yaw_change_deg, alone.yaw_change_deg);

  // Too few vectors to see yaw (under six): the gyro's alone; without it, none at all.
  const CompensationResult few = run(&good, 4);
  EXPECT_EQ(few.yaw_prior, CompensationResult::Prior::alone);
  EXPECT_EQ(few.yaw_change_deg, truth);
  EXPECT_EQ(run(nullptr, 4).yaw_change_deg, 0.0);
  std::printf("yaw %.5f true: vectors %.5f (sigma %.5f), fused %.5f, refused prior -> %.5f\n", truth,
              alone.yaw_change_deg, alone.vector_yaw_sigma_deg, fused.yaw_change_deg, refused.yaw_change_deg);
}

TEST(AttitudeHistory, YawIsFittedOnlyWhereEveryFixHasIt) {
  AttitudeHistory h;
  const double period = 1001.0 / 30000.0;
  auto yaw = [](double t) { return 0.5 + 1.5 * t; };
  for (int k = 0; k < 40; ++k) {
    const double t = 0.0137 + k * period;
    h.add({t, 0.0, 0.0, k == 30 ? std::nan("") : yaw(t)});  // one field blind in yaw
  }
  const auto both = h.between(0.5, 0.5 + period);
  ASSERT_TRUE(both.has_value());
  EXPECT_NEAR(both->second.yaw_deg - both->first.yaw_deg, 1.5 * period, 1e-9);
  const double t_blind = 0.0137 + 30 * period;
  const auto near_blind = h.between(t_blind - 0.5 * period, t_blind + 0.5 * period);
  ASSERT_TRUE(near_blind.has_value());  // roll and pitch still
  EXPECT_TRUE(std::isnan(near_blind->first.yaw_deg));
  // A skyline fix has no yaw at all.
  AttitudeHistory skyline;
  for (int k = 0; k < 40; ++k) skyline.add({0.0137 + k * period, 1.0, 0.0});
  EXPECT_TRUE(std::isnan(skyline.between(0.5, 0.5 + period)->second.yaw_deg));
}

TEST(AttitudeHistory, OneFitBetweenTwoFieldsRecoversTheRotation) {
  AttitudeHistory h;
  // Fixes every 1/29.97 s offset from the query times, on a smooth quadratic motion.
  auto roll = [](double t) { return 3.0 + 5.0 * t - 4.0 * t * t; };
  auto pitch = [](double t) { return -1.0 + 2.0 * t + 3.0 * t * t; };
  const double period = 1001.0 / 30000.0;
  for (int k = 0; k < 40; ++k) {
    const double t = 0.0137 + k * period;
    h.add({t, roll(t), pitch(t)});
  }
  const double t0 = 0.5, t1 = 0.5 + period;
  const auto both = h.between(t0, t1);
  ASSERT_TRUE(both.has_value());
  EXPECT_NEAR(both->first.roll_deg, roll(t0), 1e-9);
  EXPECT_NEAR(both->second.roll_deg - both->first.roll_deg, roll(t1) - roll(t0), 1e-9);
  EXPECT_NEAR(both->second.pitch_deg - both->first.pitch_deg, pitch(t1) - pitch(t0), 1e-9);
  EXPECT_TRUE(h.settled(t1));
  EXPECT_FALSE(h.settled(0.0137 + 39 * period - 0.05));
  // Before the first fix there is no attitude; after the last, a pair ending at most one frame
  // (max_lead_s) after it is extrapolated along the line of the fixes before (the forward frame
  // that covers it lost its skyline), a pair ending later has none.
  const double last = 0.0137 + 39 * period;
  EXPECT_FALSE(h.between(0.0, period).has_value());
  const auto lead = h.between(last - 0.1 * period, last + 0.9 * period);
  ASSERT_TRUE(lead.has_value());
  const double rotation = roll(last + 0.9 * period) - roll(last - 0.1 * period);
  EXPECT_NEAR(lead->second.roll_deg - lead->first.roll_deg, rotation, 0.1 * std::abs(rotation));
  EXPECT_FALSE(h.between(last + 0.5 * period, last + 1.5 * period).has_value());
  EXPECT_FALSE(h.between(5.0, 5.0 + period).has_value());
}

TEST(AttitudeHistory, AFewFramesWithoutASkylineAreBridgedByALine) {
  // A gusty roll (8 deg/s at its fastest) whose skyline drops out for one, then two forward
  // frames before the pair; the first forward fix after the pair is in, as the session
  // measures it by default (min_fixes_after 1). Measured as level, the pair would keep its whole
  // rotation (0.27 degree between the fields at the fastest).
  AttitudeSmoothingParams params;
  params.min_fixes_after = 1;
  const double period = 1001.0 / 30000.0;
  auto roll = [](double t) { return 4.0 * std::sin(2.0 * t); };
  auto pitch = [](double t) { return 1.5 * std::cos(3.0 * t); };
  for (int missing = 1; missing <= 2; ++missing) {
    for (double phase = 0.0; phase < 1.0; phase += 0.25) {
      AttitudeHistory h(params);
      const double t0 = 1.0 + phase * period, t1 = t0 + period;
      for (int k = 0; k < 60; ++k) {
        const double t = 0.01 + k * period;
        // The frames whose fields fall around the pair are lost; the first after t1 is kept.
        if (t > t0 - missing * period && t < t1) continue;
        if (t > t1 + period) break;
        h.add({t, roll(t), pitch(t)});
      }
      const auto both = h.between(t0, t1);
      ASSERT_TRUE(both.has_value()) << missing << " frames missing, phase " << phase;
      // The rotation left in the pair, against the whole of it (measured as level): a tenth
      // with one frame lost, up to a quarter with two (25.3 % at worst here: a line through two
      // fixes four frames apart bends off the gust).
      const double true_roll = roll(t1) - roll(t0), true_pitch = pitch(t1) - pitch(t0);
      const double left = std::hypot(both->second.roll_deg - both->first.roll_deg - true_roll,
                                     both->second.pitch_deg - both->first.pitch_deg - true_pitch);
      EXPECT_LT(left, (missing == 1 ? 0.1 : 0.3) * std::hypot(true_roll, true_pitch))
          << missing << " frames missing, phase " << phase;
      EXPECT_NEAR(both->second.roll_deg, roll(t1), 0.05);
    }
  }
  // Past max_gap_s there is nothing to bridge: no attitude rather than a guess.
  AttitudeHistory h(params);
  for (double t : {0.80, 0.83, 0.87, 1.10, 1.13}) h.add({t, roll(t), pitch(t)});
  EXPECT_FALSE(h.between(0.95, 0.95 + period).has_value());
}

TEST(AttitudeHistory, TheRotationsErrorIsWhatItsFixesScatterBy) {
  // The error between() gives with the rotation, against the rotation's actual error: on fixes
  // with 0.02 degree of noise it is calibrated (the errors over it have an rms near one); on
  // fixes that jump between two lines 0.5 degree apart (a skyline taking a rail and the horizon
  // in turn) it is many times larger, so that a fusion leaves such a rotation to the gyro.
  const double period = 1001.0 / 30000.0;
  auto roll = [](double t) { return 3.0 * std::sin(1.5 * t); };
  for (const bool jumps : {false, true}) {
    cv::RNG rng(11);
    AttitudeHistory h;
    double z2 = 0.0, mean_error = 0.0;
    int n = 0;
    for (int k = 0; k < 400; ++k) {
      const double t = 0.01 + k * period;
      const double jump = jumps && k % 2 == 1 ? 0.5 : 0.0;
      h.add({t, roll(t) + rng.gaussian(0.02) + jump, rng.gaussian(0.02) + 0.4 * jump});
      const double t1 = t - 0.11, t0 = t1 - period;
      if (k < 10) continue;
      RotationError e;
      const auto both = h.between(t0, t1, &e);
      ASSERT_TRUE(both.has_value());
      ASSERT_TRUE(std::isfinite(e.roll_deg) && std::isfinite(e.pitch_deg));
      const double err = both->second.roll_deg - both->first.roll_deg - (roll(t1) - roll(t0));
      z2 += err * err / (e.roll_deg * e.roll_deg);
      mean_error += e.roll_deg;
      ++n;
    }
    mean_error /= n;
    const double z_rms = std::sqrt(z2 / n);
    std::printf("%s: rotation error given %.5f deg, actual over given rms %.2f\n", jumps ? "two lines" : "smooth",
                mean_error, z_rms);
    if (!jumps) {
      EXPECT_GT(z_rms, 0.6);
      EXPECT_LT(z_rms, 1.6);
      EXPECT_LT(mean_error, 0.006);
    } else {
      EXPECT_GT(mean_error, 0.05);
    }
  }
}

TEST(AttitudeHistory, SmoothingCutsTheSkylinesFrameToFrameNoise) {
  // 0.02 degree of noise per fix; the rotation between two fields must come out far finer.
  cv::RNG rng(3);
  const double period = 1001.0 / 30000.0;
  std::vector<double> errors;
  AttitudeHistory h;
  for (int k = 0; k < 400; ++k) {
    const double t = 0.01 + k * period;
    h.add({t, 2.0 * std::sin(t) + rng.gaussian(0.02), rng.gaussian(0.02)});
    // As a stream would: the pair of fields whose fixes have all come in.
    const double t1 = t - 0.11, t0 = t1 - period;
    if (k < 10) continue;
    ASSERT_TRUE(h.settled(t1));
    const auto both = h.between(t0, t1);
    ASSERT_TRUE(both.has_value()) << k;
    errors.push_back(both->second.roll_deg - both->first.roll_deg - 2.0 * (std::sin(t1) - std::sin(t0)));
  }
  double ss = 0;
  for (double e : errors) ss += e * e;
  const double rms = std::sqrt(ss / double(errors.size()));
  std::printf("rotation between fields: rms error %.5f deg from fixes of 0.02 deg noise\n", rms);
  // Differencing two raw fixes would give 0.028 degree; one fit over +-0.1 s gives ~0.005.
  EXPECT_LT(rms, 0.008);
}

TEST(TiltedCamera, AltitudeIsTheDepthAlongTheAxisAndHeightIsVertical) {
  // A motion field whose direction vectors all show the same translation, as over flat ground.
  MotionField field;
  const double disparity = 9.0;
  std::vector<MotionVector> vectors;
  for (int r = 0; r < 7; ++r) {
    for (int c = 0; c < 20; ++c) {
      BlockMotion b;
      b.centre_px = {15.5 + 32.0 * c, 31.0 + 64.0 * r};
      b.status = BlockStatus::trusted;
      b.u_px = 0.0;
      b.v_px = -disparity;
      b.direction_vector = true;
      field.blocks.push_back(b);
      vectors.push_back({b.u_px, b.v_px, b.centre_px});
    }
  }
  field.trusted_blocks = field.feature_blocks = static_cast<int>(field.blocks.size());
  field.direction = findDirection(vectors, {319.5, 239.5}, {});
  ASSERT_TRUE(field.direction.valid);
  gps::SpeedSample speed;
  speed.valid = true;
  speed.speed_mps = 9.0 * 30.0 / 800.0 / (1001.0 / 30000.0);  // level: H = f b / d = 30 m
  altitude::AltitudeParams params;
  altitude::AltitudeEstimator level(params, {});
  const altitude::AltitudeSample s0 = level.update(field, 0.0, 1001.0 / 30000.0, speed);
  EXPECT_NEAR(s0.altitude_raw_m, 30.0, 1e-9);
  EXPECT_NEAR(s0.height_m, s0.altitude_m, 1e-12);
  // Nose 10 degrees down, flying forward: the baseline has a component along the tilted axis,
  // only cos(10) of it shifts the image; the axis is 10 degrees off the vertical.
  altitude::AltitudeEstimator tilted(params, {});
  const Attitude nose_down{0.0, -10.0, 0.0};
  const altitude::AltitudeSample s1 = tilted.update(field, 0.0, 1001.0 / 30000.0, speed, &nose_down);
  const double c10 = std::cos(10.0 * core::kPi / 180.0);
  EXPECT_NEAR(s1.altitude_raw_m, 30.0 * c10, 1e-9);
  EXPECT_NEAR(s1.height_m, s1.altitude_m * c10, 1e-9);
  EXPECT_TRUE(s1.attitude_known);
  // Rolled instead: flying forward, the baseline stays in the image plane; only height changes.
  altitude::AltitudeEstimator rolled(params, {});
  const Attitude right_wing_down{10.0, 0.0, 0.0};
  const altitude::AltitudeSample s2 = rolled.update(field, 0.0, 1001.0 / 30000.0, speed, &right_wing_down);
  EXPECT_NEAR(s2.altitude_raw_m, 30.0, 1e-9);
  EXPECT_NEAR(s2.height_m, s2.altitude_m * c10, 1e-9);
}

}  // namespace
}  // namespace monoalt::vision
