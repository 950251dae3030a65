// Visual gyro (SPEC section 4, issue 13): real landscape photographs viewed at two known attitudes
// through the exact pure-rotation homography (blur, sensor noise, one field of each frame), near
// ground with parallax, the simulator's own forward renderer, and frames the gyro must refuse.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <hwy/targets.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/sim/forward_camera.hpp"
#include "monoalt/vision/visual_gyro.hpp"
#include "support/gyro_scenes.hpp"
#include "unit/vision/target_mock.hpp"

namespace monoalt::vision {
namespace {

namespace g = monoalt::test::gyro;

constexpr double kFrame_s = 1001.0 / 30000.0;  // one forward frame: the pipeline uses one field of each

cv::Mat loadPhoto(const std::string& name) { return cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/" + name); }

/// Each photograph's distant world, made once for all tests.
const g::PhotoWorld& world(const std::string& file, double centre_y_frac) {
  static std::map<std::string, std::unique_ptr<g::PhotoWorld>> cache;
  const std::string key = file + "@" + std::to_string(centre_y_frac);
  auto& w = cache[key];
  if (!w) {
    const cv::Mat photo = loadPhoto(file);
    if (photo.empty()) throw std::runtime_error("cannot read " + file);
    w = std::make_unique<g::PhotoWorld>(g::makePhotoWorld(photo, centre_y_frac));
  }
  return *w;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * static_cast<double>(v.size())))];
}

/// |error| of each axis over the valid results, and the statuses.
struct Errors {
  std::vector<double> roll, pitch, yaw;
  std::map<GyroStatus, int> status;
  int valid = 0, total = 0;
  void add(const GyroResult& r, const g::ViewAttitude& truth) {
    ++total;
    ++status[r.status];
    if (!r.valid) return;
    ++valid;
    roll.push_back(std::abs(r.roll_change_deg - truth.roll_deg));
    pitch.push_back(std::abs(r.pitch_change_deg - truth.pitch_deg));
    yaw.push_back(std::abs(r.yaw_change_deg - truth.yaw_deg));
  }
  void add(const Errors& o) {
    roll.insert(roll.end(), o.roll.begin(), o.roll.end());
    pitch.insert(pitch.end(), o.pitch.begin(), o.pitch.end());
    yaw.insert(yaw.end(), o.yaw.begin(), o.yaw.end());
    valid += o.valid;
    total += o.total;
  }
  [[nodiscard]] double worstMedian() const {
    return std::max({quantile(roll, 0.5), quantile(pitch, 0.5), quantile(yaw, 0.5)});
  }
  [[nodiscard]] double worstP95() const {
    return std::max({quantile(roll, 0.95), quantile(pitch, 0.95), quantile(yaw, 0.95)});
  }
  void print(const char* label) const {
    std::printf(
        "  %-16s valid %3d/%3d  |error| median / p95 (deg): roll %.4f / %.4f  pitch %.4f / %.4f  yaw %.4f / %.4f",
        label, valid, total, quantile(roll, 0.5), quantile(roll, 0.95), quantile(pitch, 0.5), quantile(pitch, 0.95),
        quantile(yaw, 0.5), quantile(yaw, 0.95));
    for (const auto& [s, n] : status)
      if (s != GyroStatus::ok) std::printf("  %s: %d", gyroStatusName(s), n);
    std::printf("\n");
  }
};

/// Two views at attitudes drawn around a random base, blurred (0.7 px), noisy (sigma 2), top fields.
struct Pair {
  cv::Mat f0, f1;
  g::ViewAttitude a0, a1, truth;
};

Pair randomPair(const g::PhotoWorld& w, g::Rand& rnd, double max_step_deg, std::uint64_t seed, bool grey = true,
                const g::Ground* ground = nullptr, double speed_mps = 0.0, double base_roll_deg = 10.0) {
  Pair p;
  p.a0 = {rnd.uniform(-base_roll_deg, base_roll_deg), rnd.uniform(-4, 4), rnd.uniform(-3, 3)};
  p.a1 = {p.a0.roll_deg + rnd.uniform(-max_step_deg, max_step_deg),
          p.a0.pitch_deg + rnd.uniform(-max_step_deg, max_step_deg),
          p.a0.yaw_deg + rnd.uniform(-max_step_deg, max_step_deg)};
  const double along = 37.0 * static_cast<double>(seed % 16);
  p.f0 = g::field(g::degrade(g::renderView(w, p.a0, {}, ground, along), 0.7, 2.0, 2 * seed), 0);
  p.f1 =
      g::field(g::degrade(g::renderView(w, p.a1, {}, ground, along + speed_mps * kFrame_s), 0.7, 2.0, 2 * seed + 1), 0);
  if (grey) {
    cv::cvtColor(p.f0, p.f0, cv::COLOR_BGR2GRAY);
    cv::cvtColor(p.f1, p.f1, cv::COLOR_BGR2GRAY);
  }
  p.truth = g::trueIncrement(p.a0, p.a1);
  return p;
}

GyroParams fieldParams() {
  GyroParams params;
  params.row_scale = 2;
  return params;
}

GyroResult measurePair(const cv::Mat& f0, const cv::Mat& f1, const GyroParams& params, const GyroHint& hint = {},
                       const GyroHint& hint1 = {}) {
  VisualGyro gyro(params);
  gyro.update(f0, 100.0, hint);
  return gyro.update(f1, 100.0 + kFrame_s, hint1);
}

// Every photograph of data/horizon but the night view from orbit: jagged mountains, a shoreline
// behind an island, storm clouds over a plain, a lake with a pier, dunes, a hazy city, bridge
// cables across a blank sky, a sea through dune grass. Rolls, pitches and yaws up to 1 degree
// per axis between two fields one frame apart, around attitudes of +-10 degrees of roll.
TEST(VisualGyro, RecoversTheRotationOnRealLandscapes) {
  Errors all;
  std::uint64_t seed = 1;
  for (const g::PhotoCase& pc : g::photoCases()) {
    const g::PhotoWorld& w = world(pc.file, pc.centre_y_frac);
    g::Rand rnd{seed * 7919};
    Errors e;
    for (int k = 0; k < 10; ++k, ++seed) {
      const Pair p = randomPair(w, rnd, 1.0, seed);
      e.add(measurePair(p.f0, p.f1, fieldParams()), p.truth);
    }
    e.print(pc.label);
    EXPECT_GE(e.valid, 9) << pc.label;
    EXPECT_LT(e.worstMedian(), 0.01) << pc.label;
    EXPECT_LT(e.worstP95(), 0.04) << pc.label;
    all.add(e);
  }
  all.print("all photographs");
  EXPECT_GE(all.valid, 78);
  EXPECT_LT(all.worstMedian(), 0.0025);
  EXPECT_LT(all.worstP95(), 0.012);
}

TEST(VisualGyro, ColourAndGreyFieldsGiveTheSameRotation) {
  const g::PhotoWorld& w = world("horizon_sea_island_1.jpg", 0.55);
  g::Rand rnd{3};
  const Pair p = randomPair(w, rnd, 1.0, 77, false);
  cv::Mat grey0, grey1;
  cv::cvtColor(p.f0, grey0, cv::COLOR_BGR2GRAY);
  cv::cvtColor(p.f1, grey1, cv::COLOR_BGR2GRAY);
  const GyroResult bgr = measurePair(p.f0, p.f1, fieldParams());
  const GyroResult grey = measurePair(grey0, grey1, fieldParams());
  ASSERT_TRUE(bgr.valid);
  EXPECT_EQ(bgr.roll_change_deg, grey.roll_change_deg);
  EXPECT_EQ(bgr.pitch_change_deg, grey.pitch_change_deg);
  EXPECT_EQ(bgr.yaw_change_deg, grey.yaw_change_deg);
  EXPECT_LT(std::abs(bgr.roll_change_deg - p.truth.roll_deg), 0.01);
}

// The two fields of one frame (bottom field, row offset 1, then the next frame's top field), a
// strided view of every other row, and whole progressive frames: the geometry follows the rows.
TEST(VisualGyro, FieldsOfEitherParityAndWholeFrames) {
  const g::PhotoWorld& w = world("horizon_mountains_meadow_1.jpg", 0.3);
  g::Rand rnd{5};
  Errors mixed, strided, frames;
  for (int k = 0; k < 6; ++k) {
    g::ViewAttitude a0{rnd.uniform(-10, 10), rnd.uniform(-4, 4), rnd.uniform(-3, 3)};
    g::ViewAttitude a1{a0.roll_deg + rnd.uniform(-1, 1), a0.pitch_deg + rnd.uniform(-1, 1),
                       a0.yaw_deg + rnd.uniform(-1, 1)};
    cv::Mat frame0, frame1;
    cv::cvtColor(g::degrade(g::renderView(w, a0), 0.7, 2.0, 900 + 2 * k), frame0, cv::COLOR_BGR2GRAY);
    cv::cvtColor(g::degrade(g::renderView(w, a1), 0.7, 2.0, 901 + 2 * k), frame1, cv::COLOR_BGR2GRAY);
    const g::ViewAttitude truth = g::trueIncrement(a0, a1);
    GyroHint bottom, top;
    bottom.row_offset_px = 1.0;
    top.row_offset_px = 0.0;
    mixed.add(measurePair(g::field(frame0, 1), g::field(frame1, 0), fieldParams(), bottom, top), truth);
    // Every other row as a view into the frame, no copy (what the forward pipeline passes).
    const cv::Mat view0(frame0.rows / 2, frame0.cols, CV_8UC1, frame0.data, 2 * frame0.step);
    const cv::Mat view1(frame1.rows / 2, frame1.cols, CV_8UC1, frame1.data, 2 * frame1.step);
    strided.add(measurePair(view0, view1, fieldParams()), truth);
    GyroParams progressive;
    progressive.row_scale = 1;
    frames.add(measurePair(frame0, frame1, progressive), truth);
  }
  mixed.print("bottom then top");
  strided.print("strided view");
  frames.print("whole frames");
  for (const Errors* e : {&mixed, &strided, &frames}) {
    EXPECT_EQ(e->valid, 6);
    EXPECT_LT(e->worstMedian(), 0.006);
    EXPECT_LT(e->worstP95(), 0.012);
  }
}

// Sizes that are no multiple of the vector width or of two (the kernels' tails, odd rows).
TEST(VisualGyro, AnyImageSize) {
  g::Camera cam;
  cam.width = 651;
  cam.height = 487;
  const cv::Mat photo = loadPhoto("horizon_sea_island_1.jpg");
  ASSERT_FALSE(photo.empty());
  const g::PhotoWorld w = g::makePhotoWorld(photo, 0.55, cam);
  g::Rand rnd{31};
  Errors e;
  for (int k = 0; k < 4; ++k) {
    const g::ViewAttitude a0{rnd.uniform(-10, 10), rnd.uniform(-4, 4), rnd.uniform(-3, 3)};
    const g::ViewAttitude a1{a0.roll_deg + rnd.uniform(-1, 1), a0.pitch_deg + rnd.uniform(-1, 1),
                             a0.yaw_deg + rnd.uniform(-1, 1)};
    cv::Mat f0, f1;
    cv::cvtColor(g::field(g::degrade(g::renderView(w, a0, cam), 0.7, 2.0, 9100 + 2 * k), 0), f0, cv::COLOR_BGR2GRAY);
    cv::cvtColor(g::field(g::degrade(g::renderView(w, a1, cam), 0.7, 2.0, 9101 + 2 * k), 0), f1, cv::COLOR_BGR2GRAY);
    ASSERT_EQ(f0.rows, 243);
    // The field's principal point: the frame's centre, (650 / 2, 486 / 2) in full-frame pixels.
    GyroParams params = fieldParams();
    params.principal_x_px = 0.5 * (cam.width - 1);
    params.principal_y_px = 0.5 * (cam.height - 1);
    e.add(measurePair(f0, f1, params), g::trueIncrement(a0, a1));
  }
  e.print("651x487 frames");
  EXPECT_EQ(e.valid, 4);
  EXPECT_LT(e.worstP95(), 0.006);
}

// A ground plane 10 m below, flown over at 30 m/s (1 m between the fields), seen below the
// distant mountains, nose 1-4 degrees down: its image moves with the translation by up to ~9 px
// at the bottom of the view, where a rotation of 0.01 degree is 0.09 px.
TEST(VisualGyro, NearGroundWithParallaxIsWeightedOut) {
  const g::PhotoWorld& w = world("horizon_mountains_meadow_1.jpg", 0.3);
  const cv::Mat texture = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  ASSERT_FALSE(texture.empty());
  const g::Ground ground = g::makeGround(texture, 0.1, 10.0, 1000.0);
  GyroParams no_weighting = fieldParams();
  no_weighting.near_ground_start_px = 1e4;
  no_weighting.near_ground_end_px = 1e4 + 1.0;
  g::Rand rnd{11};
  Errors weighted, unweighted, banked_level_hint, banked_true_hint;
  for (int k = 0; k < 8; ++k) {
    // Nose down a little: more near ground in view.
    Pair p;
    p.a0 = {rnd.uniform(-5, 5), rnd.uniform(-4, -1), rnd.uniform(-3, 3)};
    p.a1 = {p.a0.roll_deg + rnd.uniform(-1, 1), p.a0.pitch_deg + rnd.uniform(-1, 1), p.a0.yaw_deg + rnd.uniform(-1, 1)};
    cv::cvtColor(g::field(g::degrade(g::renderView(w, p.a0, {}, &ground, 40.0 * k), 0.7, 2.0, 6100 + 2 * k), 0), p.f0,
                 cv::COLOR_BGR2GRAY);
    cv::cvtColor(
        g::field(g::degrade(g::renderView(w, p.a1, {}, &ground, 40.0 * k + 30.0 * kFrame_s), 0.7, 2.0, 6101 + 2 * k),
                 0),
        p.f1, cv::COLOR_BGR2GRAY);
    p.truth = g::trueIncrement(p.a0, p.a1);
    weighted.add(measurePair(p.f0, p.f1, fieldParams()), p.truth);
    unweighted.add(measurePair(p.f0, p.f1, no_weighting), p.truth);
  }
  // Banked 30 degrees: the level line through the centre no longer separates sky from ground;
  // the horizon's roll and offset as a hint (from the skyline) put the weight's line right.
  const cv::Mat photo = loadPhoto("horizon_mountains_meadow_1.jpg");
  const g::PhotoWorld wide = g::makePhotoWorld(photo, 0.3, {}, 34.0);  // the view stays inside the photo
  for (int k = 0; k < 6; ++k) {
    Pair p = randomPair(wide, rnd, 1.0, 3100 + k, true, &ground, 30.0, 2.0);
    const double bank = k % 2 ? 30.0 : -30.0;
    p.a0.roll_deg += bank;
    p.a1.roll_deg += bank;
    cv::cvtColor(g::field(g::degrade(g::renderView(wide, p.a0, {}, &ground, 0.0), 0.7, 2.0, 7000 + 2 * k), 0), p.f0,
                 cv::COLOR_BGR2GRAY);
    cv::cvtColor(
        g::field(g::degrade(g::renderView(wide, p.a1, {}, &ground, 30.0 * kFrame_s), 0.7, 2.0, 7001 + 2 * k), 0), p.f1,
        cv::COLOR_BGR2GRAY);
    p.truth = g::trueIncrement(p.a0, p.a1);
    GyroHint hint;
    hint.horizon_roll_deg = p.a0.roll_deg;
    hint.horizon_offset_px = 500.0 * std::tan(p.a0.pitch_deg * g::kDeg);
    banked_level_hint.add(measurePair(p.f0, p.f1, fieldParams()), p.truth);
    banked_true_hint.add(measurePair(p.f0, p.f1, fieldParams(), hint, hint), p.truth);
  }
  weighted.print("weighted");
  unweighted.print("not weighted");
  banked_level_hint.print("bank, level hint");
  banked_true_hint.print("bank, horizon hint");
  EXPECT_EQ(weighted.valid, 8);
  EXPECT_LT(weighted.worstMedian(), 0.003);
  EXPECT_LT(weighted.worstP95(), 0.008);
  // The weighting is what does it: without, pairs are lost or worse.
  EXPECT_TRUE(unweighted.valid < weighted.valid || unweighted.worstP95() > 1.5 * weighted.worstP95());
  EXPECT_EQ(banked_true_hint.valid, 6);
  EXPECT_LT(banked_true_hint.worstP95(), 0.007);
  EXPECT_LT(banked_level_hint.worstP95(), 0.03);
}

// Auto exposure between the fields: 8 % brighter and 6 grey levels down.
TEST(VisualGyro, BrightnessChangeBetweenFields) {
  const g::PhotoWorld& w = world("horizon_sea_island_1.jpg", 0.55);
  g::Rand rnd{13};
  Errors e;
  for (int k = 0; k < 4; ++k) {
    Pair p = randomPair(w, rnd, 1.0, 4000 + k);
    p.f1.convertTo(p.f1, CV_8U, 1.08, -6.0);
    const GyroResult r = measurePair(p.f0, p.f1, fieldParams());
    e.add(r, p.truth);
    if (!r.valid) continue;
    EXPECT_NEAR(r.gain, 1.08, 0.01);
    EXPECT_NEAR(r.offset, -6.0, 1.5);
  }
  e.print("brightness step");
  EXPECT_EQ(e.valid, 4);
  EXPECT_LT(e.worstP95(), 0.006);
}

/// A straight horizon and nothing else: bright sky above, dark ground below, noise.
cv::Mat straightHorizon(double roll_deg, double offset_px, std::uint64_t seed) {
  cv::Mat f(480, 640, CV_32FC1);
  const double r = roll_deg * g::kDeg, c = std::cos(r), s = std::sin(r);
  for (int y = 0; y < 480; ++y)
    for (int x = 0; x < 640; ++x) {
      const double below = (x - 319.5) * s + (y - 239.5) * c - offset_px;
      f.at<float>(y, x) = static_cast<float>(60.0 + 140.0 / (1.0 + std::exp(below / 0.8)));
    }
  cv::Mat bgr, out;
  f.convertTo(out, CV_8U);
  cv::cvtColor(out, bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(g::field(g::degrade(bgr, 0.7, 2.0, seed), 0), out, cv::COLOR_BGR2GRAY);
  return out;
}

// A straight horizon shows roll and pitch but not yaw (a turn slides the line along itself).
TEST(VisualGyro, StraightHorizonAloneCannotSeeYaw) {
  const double f = 500.0;
  const cv::Mat f0 = straightHorizon(3.0, f * std::tan(1.0 * g::kDeg), 1);
  const cv::Mat f1 = straightHorizon(3.4, f * std::tan(0.8 * g::kDeg), 2);
  const GyroResult r = measurePair(f0, f1, fieldParams());
  std::printf("  straight horizon: %s, roll %+.4f pitch %+.4f, sigma roll %.4f pitch %.4f yaw %.4f deg\n",
              gyroStatusName(r.status), r.roll_change_deg, r.pitch_change_deg, r.sigma_roll_deg, r.sigma_pitch_deg,
              r.sigma_yaw_deg);
  EXPECT_FALSE(r.valid);
  EXPECT_EQ(r.status, GyroStatus::degenerate);
  EXPECT_TRUE(r.roll_pitch_valid);
  EXPECT_GT(r.sigma_yaw_deg, 5.0 * std::max(r.sigma_roll_deg, r.sigma_pitch_deg));
  // The line's roll is the camera's roll about the nose; its offset moves by f tan(pitch).
  EXPECT_NEAR(r.roll_change_deg, 0.4, 0.01);
  EXPECT_NEAR(r.pitch_change_deg, -0.2, 0.01);
}

struct Refusal {
  const char* name;
  cv::Mat f0, f1;
  GyroStatus expected;  ///< diverged: diverged or poor_fit
};

cv::Mat noisy(const cv::Mat& grey, double sigma, std::uint64_t seed) {
  cv::Mat bgr, out;
  cv::cvtColor(grey, bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(g::degrade(bgr, 0.0, sigma, seed), out, cv::COLOR_BGR2GRAY);
  return out;
}

TEST(VisualGyro, RefusesWhatItCannotRegister) {
  const cv::Mat grey(240, 640, CV_8UC1, cv::Scalar(128));
  cv::Mat ramp(240, 640, CV_8UC1);  // a clear sky: brighter towards the horizon, nothing else
  for (int y = 0; y < 240; ++y) ramp.row(y).setTo(90 + y / 3);
  const g::PhotoWorld& w = world("horizon_mountains_meadow_1.jpg", 0.3);
  g::Rand rnd{17};
  const Pair p = randomPair(w, rnd, 1.0, 5000);
  cv::Mat fog0, fog1, dark0, dark1;  // 3 % of the contrast left; 5 % of the light
  p.f0.convertTo(fog0, CV_8U, 0.03, 150.0);
  p.f1.convertTo(fog1, CV_8U, 0.03, 150.0);
  p.f0.convertTo(dark0, CV_8U, 0.05, 0.0);
  p.f1.convertTo(dark1, CV_8U, 0.05, 0.0);
  cv::Mat noise0(240, 640, CV_8UC1), noise1(240, 640, CV_8UC1);
  cv::RNG rng(3);
  rng.fill(noise0, cv::RNG::UNIFORM, 0, 256);
  rng.fill(noise1, cv::RNG::UNIFORM, 0, 256);
  const Pair other = randomPair(world("horizon_aerial_city_tilted_haze_1.jpg", 0.45), rnd, 1.0, 5001);
  const std::vector<Refusal> cases = {
      {"uniform grey", noisy(grey, 2.0, 1), noisy(grey, 2.0, 2), GyroStatus::textureless},
      {"blank sky", noisy(ramp, 2.0, 3), noisy(ramp, 2.0, 4), GyroStatus::textureless},
      {"white (lens flare)", noisy(cv::Mat(240, 640, CV_8UC1, cv::Scalar(252)), 2.0, 5),
       noisy(cv::Mat(240, 640, CV_8UC1, cv::Scalar(252)), 2.0, 6), GyroStatus::textureless},
      {"fog", noisy(fog0, 2.0, 7), noisy(fog1, 2.0, 8), GyroStatus::textureless},
      {"dark", noisy(dark0, 1.0, 9), noisy(dark1, 1.0, 10), GyroStatus::dark},
      {"lens covered", noisy(cv::Mat(240, 640, CV_8UC1, cv::Scalar(4)), 1.0, 11),
       noisy(cv::Mat(240, 640, CV_8UC1, cv::Scalar(4)), 1.0, 12), GyroStatus::dark},
      {"covered after", p.f0, noisy(cv::Mat(240, 640, CV_8UC1, cv::Scalar(4)), 1.0, 13), GyroStatus::dark},
      {"pure noise", noise0, noise1, GyroStatus::diverged},
      {"another scene", p.f0, other.f1, GyroStatus::diverged},
  };
  for (const Refusal& c : cases) {
    const GyroResult r = measurePair(c.f0, c.f1, fieldParams());
    std::printf("  %-18s %-12s points %5d  correlation %.2f  inliers %5d\n", c.name, gyroStatusName(r.status), r.points,
                r.correlation, r.inliers);
    EXPECT_FALSE(r.valid) << c.name;
    // A registration that fails may end anywhere: not converging, or converging to a poor fit.
    if (c.expected == GyroStatus::diverged) {
      EXPECT_TRUE(r.status == GyroStatus::diverged || r.status == GyroStatus::poor_fit)
          << c.name << ": " << gyroStatusName(r.status);
    } else {
      EXPECT_EQ(r.status, c.expected) << c.name << ": " << gyroStatusName(r.status);
    }
    EXPECT_EQ(r.confidence, 0.0) << c.name;
  }
  // The real pair itself is fine (the cases above fail for what was done to it).
  EXPECT_TRUE(measurePair(p.f0, p.f1, fieldParams()).valid);
}

// A stream along a fast attitude profile (rolling at up to 30 deg/s): the prediction from the
// last rate, no measurement across a gap or backwards in time, bad input skipped.
TEST(VisualGyro, StreamOfFields) {
  const g::PhotoWorld& w = world("horizon_sea_dune_grass_1.jpg", 0.4);
  auto attitude = [](double t) {
    return g::ViewAttitude{4.0 * std::sin(2.0 * g::kPi * t / 0.8), 1.5 * std::sin(2.0 * g::kPi * t / 1.3),
                           2.0 * std::sin(2.0 * g::kPi * t / 2.1)};
  };
  VisualGyro gyro(fieldParams());
  Errors e;
  std::vector<GyroStatus> statuses;
  const double base_utc = 1780000000.0;
  double previous_t = 0.0, previous_utc = 0.0;
  for (int k = 0; k < 14; ++k) {
    const double t = k * kFrame_s + (k >= 10 ? 0.5 : 0.0);            // a gap before field 10
    const double utc = k == 12 ? previous_utc - 0.01 : base_utc + t;  // field 12 goes back in time
    const cv::Mat f = g::field(g::degrade(g::renderView(w, attitude(t)), 0.7, 2.0, 6000 + k), 0);
    if (k == 7) {  // a bad frame in between: refused, the previous field kept
      EXPECT_EQ(gyro.update(cv::Mat(240, 640, CV_16UC1, cv::Scalar(0)), utc - 0.001).status, GyroStatus::bad_input);
    }
    const GyroResult r = gyro.update(f, utc);
    statuses.push_back(r.status);
    if (r.status != GyroStatus::no_previous) {
      EXPECT_NEAR(r.interval_s, utc - previous_utc, 1e-9);
      e.add(r, g::trueIncrement(attitude(previous_t), attitude(t)));
    }
    previous_t = t;
    previous_utc = utc;
  }
  e.print("stream");
  EXPECT_EQ(statuses[0], GyroStatus::no_previous);
  EXPECT_EQ(statuses[10], GyroStatus::no_previous);  // 0.5 s since the last field: too old
  EXPECT_EQ(statuses[12], GyroStatus::no_previous);  // time went backwards
  EXPECT_EQ(e.valid, 11);
  EXPECT_EQ(e.total, 11);
  EXPECT_LT(e.worstP95(), 0.006);
}

// The simulator's forward camera (`monoalt simulate --horizon`) turns the photograph by the roll
// and shifts it by f tan(pitch): the gyro must read the same signs, and the roll exactly (a turn
// about the principal point is a rotation about the optical axis). Its pitch is a shift, not a
// rotation, so only its sign and its size within 15 % are checked; it renders no yaw.
TEST(VisualGyro, AgreesWithTheSimulatorsConventions) {
  const cv::Mat photo = loadPhoto("horizon_mountains_meadow_1.jpg");
  ASSERT_FALSE(photo.empty());
  sim::ForwardCameraParams cam;
  cam.photo_centre_row = 0.3;
  for (const bool rolling : {true, false}) {
    sim::AttitudeProfile attitude;
    attitude.start_utc_s = 0.0;
    (rolling ? attitude.roll : attitude.pitch) = {{rolling ? 5.0 : 2.0, 1.0, 0.0}};
    const sim::ForwardCameraSimulator camera(sim::HorizonScene::photo, photo, cv::Mat(), cam, attitude);
    for (const double t : {0.05, 0.3, 0.55, 0.8}) {
      const double t1 = t + kFrame_s;
      cv::Mat a, b;
      cv::cvtColor(g::field(g::degrade(camera.renderAt(t), 0.0, 2.0, 1), 0), a, cv::COLOR_BGR2GRAY);
      cv::cvtColor(g::field(g::degrade(camera.renderAt(t1), 0.0, 2.0, 2), 0), b, cv::COLOR_BGR2GRAY);
      const GyroResult r = measurePair(a, b, fieldParams());
      const double droll = attitude.rollAt(t1) - attitude.rollAt(t);
      const double dpitch = attitude.pitchAt(t1) - attitude.pitchAt(t);
      std::printf("  simulator t %.2f: roll %+.4f (truth %+.4f)  pitch %+.4f (truth %+.4f)  yaw %+.4f\n", t,
                  r.roll_change_deg, droll, r.pitch_change_deg, dpitch, r.yaw_change_deg);
      ASSERT_TRUE(r.valid);
      if (rolling) {
        EXPECT_NEAR(r.roll_change_deg, droll, 0.005);
        EXPECT_LT(std::abs(r.pitch_change_deg), 0.005);
      } else {
        EXPECT_GT(r.pitch_change_deg * dpitch, 0.0);
        EXPECT_NEAR(r.pitch_change_deg, dpitch, 0.15 * std::abs(dpitch) + 0.003);
        EXPECT_LT(std::abs(r.roll_change_deg), 0.05 * std::abs(dpitch) + 0.005);  // a shift is no rotation
      }
      EXPECT_LT(std::abs(r.yaw_change_deg), 0.005);
    }
  }
}

// eulerChange against the simulator's body axes: yaw-pitch-roll, heading = yaw.
TEST(VisualGyro, EulerChangeFollowsTheSimulatorsAxes) {
  g::Rand rnd{19};
  for (int k = 0; k < 50; ++k) {
    const g::ViewAttitude a0{rnd.uniform(-60, 60), rnd.uniform(-30, 30), rnd.uniform(-180, 180)};
    const g::ViewAttitude a1{a0.roll_deg + rnd.uniform(-3, 3), a0.pitch_deg + rnd.uniform(-3, 3),
                             a0.yaw_deg + rnd.uniform(-3, 3)};
    const cv::Matx33d q = g::cameraToWorld(a0).t() * g::cameraToWorld(a1);
    const EulerChange e = eulerChange(a0.roll_deg, a0.pitch_deg, q);
    EXPECT_NEAR(e.roll_deg, a1.roll_deg - a0.roll_deg, 1e-9);
    EXPECT_NEAR(e.pitch_deg, a1.pitch_deg - a0.pitch_deg, 1e-9);
    EXPECT_NEAR(e.yaw_deg, a1.yaw_deg - a0.yaw_deg, 1e-9);
  }
}

// The kernels give the same values on every SIMD target (integer pyramid sums, float steps in one
// order, sums over a fixed 16-lane width): so does the gyro, down to the last bit.
TEST(VisualGyro, EverySimdTargetGivesTheSameResult) {
  std::vector<Pair> pairs;
  g::Rand rnd{29};
  pairs.push_back(randomPair(world("horizon_sea_island_1.jpg", 0.55), rnd, 1.0, 9000, false));
  pairs.push_back(randomPair(world("horizon_plain_storm_1.jpg", 0.55), rnd, 1.0, 9001));
  pairs.push_back(randomPair(world("horizon_aerial_city_tilted_haze_1.jpg", 0.45), rnd, 1.0, 9002));
  std::vector<GyroResult> reference;
  std::string checked;
  for (const std::int64_t target : hwy::SupportedAndGeneratedTargets()) {
    const monoalt::test::vision::TargetMock mock(target);
    checked += std::string(" ") + hwy::TargetName(target);
    SCOPED_TRACE(std::string("target ") + hwy::TargetName(target));
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      const GyroResult r = measurePair(pairs[k].f0, pairs[k].f1, fieldParams());
      ASSERT_TRUE(r.valid);
      if (reference.size() <= k) {
        reference.push_back(r);
        continue;
      }
      const GyroResult& e = reference[k];
      EXPECT_EQ(r.roll_change_deg, e.roll_change_deg);
      EXPECT_EQ(r.pitch_change_deg, e.pitch_change_deg);
      EXPECT_EQ(r.yaw_change_deg, e.yaw_change_deg);
      EXPECT_EQ(r.sigma_yaw_deg, e.sigma_yaw_deg);
      EXPECT_EQ(r.correlation, e.correlation);
      EXPECT_EQ(r.gain, e.gain);
      EXPECT_EQ(r.points, e.points);
      EXPECT_EQ(r.inliers, e.inliers);
      EXPECT_EQ(r.iterations, e.iterations);
    }
  }
  std::printf("  same result on targets:%s\n", checked.c_str());
}

TEST(VisualGyro, BadInput) {
  GyroParams p = fieldParams();
  VisualGyro gyro(p);
  EXPECT_EQ(gyro.update(cv::Mat(), 0.0).status, GyroStatus::bad_input);
  EXPECT_EQ(gyro.update(cv::Mat(240, 640, CV_16UC1, cv::Scalar(0)), 0.0).status, GyroStatus::bad_input);
  EXPECT_EQ(gyro.update(cv::Mat(240, 640, CV_8UC4, cv::Scalar(0)), 0.0).status, GyroStatus::bad_input);
  EXPECT_EQ(gyro.update(cv::Mat(20, 64, CV_8UC1, cv::Scalar(0)), 0.0).status, GyroStatus::bad_input);
  EXPECT_EQ(gyro.update(cv::Mat(240, 640, CV_8UC1, cv::Scalar(0)), std::nan("")).status, GyroStatus::bad_input);
  p.focal_length_px = 0.0;
  EXPECT_EQ(VisualGyro(p).update(cv::Mat(240, 640, CV_8UC1, cv::Scalar(0)), 0.0).status, GyroStatus::bad_input);
  // A new size is a new geometry: no measurement across it.
  const g::PhotoWorld& w = world("horizon_sea_island_1.jpg", 0.55);
  g::Rand rnd{23};
  const Pair pr = randomPair(w, rnd, 1.0, 8000);
  EXPECT_EQ(gyro.update(pr.f0, 1.0).status, GyroStatus::no_previous);
  cv::Mat half;
  cv::resize(pr.f1, half, {320, 120});
  EXPECT_EQ(gyro.update(half, 1.0 + kFrame_s).status, GyroStatus::no_previous);
}

}  // namespace
}  // namespace monoalt::vision
