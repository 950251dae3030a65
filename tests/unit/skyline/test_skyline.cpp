// Skyline detection (SPEC section 4): real photos rotated by known angles, known-line scenes, no-horizon frames.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/core/units.hpp"
#include "monoalt/vision/skyline.hpp"

namespace monoalt::vision {
namespace {


/// A photo downscaled so that a 640x480 view of radius 400 px about `centre_y_frac` fits at any roll.
struct RotatableScene {
  cv::Mat scaled;
  cv::Point2d centre;
};

RotatableScene loadScene(const std::string& name, double centre_y_frac) {
  RotatableScene s;
  const cv::Mat photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/" + name);
  if (photo.empty()) return s;
  const double cx = 0.5 * photo.cols, cy = centre_y_frac * photo.rows;
  const double radius = std::min({cx, photo.cols - cx, cy, photo.rows - cy}) - 2.0;
  const double k = radius / 400.0;  // photo pixels per view pixel
  cv::resize(photo, s.scaled, {}, 1.0 / k, 1.0 / k, cv::INTER_AREA);
  s.centre = {cx / k, cy / k};
  return s;
}

/// The 640x480 view rotated so that its content turns by `roll_deg` counter-clockwise on screen:
/// the right side goes up, which is what a positive roll (right wing down) does to the horizon.
cv::Mat rotatedView(const RotatableScene& s, double roll_deg) {
  const double t = roll_deg * core::kPi / 180.0, c = std::cos(t), sn = std::sin(t);
  const cv::Matx23d view_to_photo(c, -sn, s.centre.x - (c * 319.5 - sn * 239.5), sn, c,
                                  s.centre.y - (sn * 319.5 + c * 239.5));
  cv::Mat out;
  cv::warpAffine(s.scaled, out, view_to_photo, {640, 480}, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_REFLECT);
  return out;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

struct PhotoCase {
  const char* file;
  double centre_y_frac;  ///< view centre, chosen so that sky and ground are both in view
};

class RotatedPhoto : public ::testing::TestWithParam<PhotoCase> {};

TEST_P(RotatedPhoto, RollFollowsTheAppliedRotation) {
  const RotatableScene scene = loadScene(GetParam().file, GetParam().centre_y_frac);
  ASSERT_FALSE(scene.scaled.empty()) << GetParam().file;
  SkylineParams params;
  SkylineWorkspace ws;
  const SkylineResult level = detectSkyline(rotatedView(scene, 0.0), params, ws);
  std::vector<double> errors;
  for (int applied = -45; applied <= 45; applied += 5) {
    const SkylineResult r = detectSkyline(rotatedView(scene, applied), params, ws);
    errors.push_back(std::abs(r.roll_deg - level.roll_deg - applied));
  }
  const double med = median(errors);
  RecordProperty("median_roll_error_deg", std::to_string(med));
  std::printf("%s: level roll %.2f deg, median |error| %.3f deg, max %.3f deg\n", GetParam().file,
              level.roll_deg, med, *std::max_element(errors.begin(), errors.end()));
  EXPECT_LE(med, 0.5) << GetParam().file;
}

// The mountain photo's sky is its top sixth: a view that stays inside the photo at every roll
// must be centred near the ridge (0.2) to hold sky at all; at 0.42 only the corners showed it.
INSTANTIATE_TEST_SUITE_P(Photos, RotatedPhoto,
                         ::testing::Values(PhotoCase{"horizon_sea_island_1.jpg", 0.5},
                                           PhotoCase{"horizon_lake_pier_dusk_1.jpg", 0.45},
                                           PhotoCase{"horizon_mountains_meadow_1.jpg", 0.2},
                                           PhotoCase{"horizon_plain_storm_1.jpg", 0.6},
                                           PhotoCase{"horizon_desert_dunes_1.jpg", 0.58}));

TEST(Skyline, InterlacedFieldGivesTheSameRoll) {
  const RotatableScene scene = loadScene("horizon_lake_pier_dusk_1.jpg", 0.45);
  ASSERT_FALSE(scene.scaled.empty());
  SkylineWorkspace ws;
  for (double applied : {-30.0, 0.0, 20.0}) {
    const cv::Mat frame = rotatedView(scene, applied);
    cv::Mat field(240, 640, CV_8UC3);
    for (int r = 0; r < 240; ++r) frame.row(2 * r).copyTo(field.row(r));
    SkylineParams frame_params, field_params;
    field_params.row_scale = 2;
    const SkylineResult a = detectSkyline(frame, frame_params, ws);
    const SkylineResult b = detectSkyline(field, field_params, ws);
    EXPECT_NEAR(b.roll_deg, a.roll_deg, 0.5) << applied;
    EXPECT_NEAR(b.horizon_offset_px, a.horizon_offset_px, 3.0) << applied;
    // The bottom field (odd rows, one frame row lower) reports the same line in frame pixels.
    cv::Mat bottom(240, 640, CV_8UC3);
    for (int r = 0; r < 240; ++r) frame.row(2 * r + 1).copyTo(bottom.row(r));
    field_params.row_offset_px = 1.0;
    const SkylineResult c = detectSkyline(bottom, field_params, ws);
    EXPECT_NEAR(c.roll_deg, a.roll_deg, 0.5) << applied;
    EXPECT_NEAR(c.horizon_offset_px, a.horizon_offset_px, 3.0) << applied;
  }
}

/// Real sky above, real ground texture below a line of known roll and offset (anti-aliased).
cv::Mat knownScene(double roll_deg, double offset_px) {
  cv::Mat sky_photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_sea_island_1.jpg");
  cv::Mat ground_photo = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  if (sky_photo.empty() || ground_photo.empty()) return {};
  cv::Mat sky, ground;
  cv::resize(sky_photo(cv::Rect(0, 0, 1000, 750)), sky, {640, 480}, 0, 0, cv::INTER_AREA);
  cv::resize(ground_photo(cv::Rect(1200, 900, 1200, 900)), ground, {640, 480}, 0, 0, cv::INTER_AREA);
  const double t = roll_deg * core::kPi / 180.0, sp = std::sin(t), cp = std::cos(t);
  cv::Mat out(480, 640, CV_8UC3);
  for (int y = 0; y < 480; ++y) {
    for (int x = 0; x < 640; ++x) {
      const double d = (x - 319.5) * sp + (y - 239.5) * cp - offset_px;  // > 0: ground
      const double a = std::clamp(0.5 + d, 0.0, 1.0);
      const cv::Vec3b s = sky.at<cv::Vec3b>(y, x), g = ground.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) out.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>((1 - a) * s[c] + a * g[c]);
    }
  }
  return out;
}

TEST(Skyline, KnownLineIsRecovered) {
  struct Row { double roll_deg, offset_px; };
  const Row rows[] = {{0, 0},    {10, 40},  {-25, -60}, {40, 30},  {-45, 0},
                      {30, -90}, {45, 90},  {-45, -90}, {-30, 90}, {20, -30}};
  SkylineParams params;
  SkylineWorkspace ws;
  for (const Row& row : rows) {
    const cv::Mat scene = knownScene(row.roll_deg, row.offset_px);
    ASSERT_FALSE(scene.empty());
    const SkylineResult r = detectSkyline(scene, params, ws);
    EXPECT_TRUE(r.valid) << row.roll_deg << " " << skylineStatusName(r.status);
    EXPECT_NEAR(r.roll_deg, row.roll_deg, 0.5);
    EXPECT_NEAR(r.horizon_offset_px, row.offset_px, 2.0);
    cv::Mat grey;
    cv::cvtColor(scene, grey, cv::COLOR_BGR2GRAY);
    const SkylineResult g = detectSkyline(grey, params, ws);
    EXPECT_TRUE(g.valid) << row.roll_deg << " grey " << skylineStatusName(g.status);
    EXPECT_NEAR(g.roll_deg, row.roll_deg, 0.5) << "grey";
    EXPECT_NEAR(g.horizon_offset_px, row.offset_px, 2.0) << "grey";
  }
}

/// knownScene's sky and ground split along `boundary_y(x)` (full-frame rows) instead of a line.
cv::Mat boundaryScene(const std::function<double(int)>& boundary_y) {
  const cv::Mat line = knownScene(0.0, 0.0);
  const cv::Mat sky = knownScene(0.0, 400.0), ground = knownScene(0.0, -400.0);
  if (line.empty()) return {};
  cv::Mat out(480, 640, CV_8UC3);
  for (int x = 0; x < 640; ++x) {
    const double b = boundary_y(x);
    for (int y = 0; y < 480; ++y) {
      const double a = std::clamp(0.5 + (y - b), 0.0, 1.0);
      const cv::Vec3b s = sky.at<cv::Vec3b>(y, x), g = ground.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) out.at<cv::Vec3b>(y, x)[c] = cv::saturate_cast<uchar>((1 - a) * s[c] + a * g[c]);
    }
  }
  return out;
}

// A ridge, a dune crest or a field's edge is no horizon: its jagged line tilts with the terrain,
// not with the aircraft. The detector refuses it rather than fit a line through it.
TEST(Skyline, AJaggedRidgeIsNotTheHorizon) {
  SkylineWorkspace ws;
  for (double amplitude_px : {6.0, 10.0}) {
    // Peaks every 40-90 px, as a mountain range seen from 5-10 km.
    const cv::Mat ridge = boundaryScene([amplitude_px](int x) {
      return 200.0 + amplitude_px * (std::sin(x / 13.0) + 0.6 * std::sin(x / 5.3 + 1.0) + 0.4 * std::sin(x / 29.0));
    });
    ASSERT_FALSE(ridge.empty());
    const SkylineResult r = detectSkyline(ridge, SkylineParams{}, ws);
    EXPECT_FALSE(r.valid) << amplitude_px << " px ridge: roll " << r.roll_deg << " rms " << r.rms_px;
  }
  // The same boundary made straight is found (the refusal is the jaggedness, not the scene).
  const SkylineResult flat = detectSkyline(boundaryScene([](int) { return 200.0; }), SkylineParams{}, ws);
  EXPECT_TRUE(flat.valid) << skylineStatusName(flat.status);
  EXPECT_NEAR(flat.horizon_offset_px, 200.0 - 239.5, 2.0);
}

// A cable or a bridge across the sky makes a straight, contrasted edge with sky on both sides;
// the horizon below it is the line, and a cable with no horizon in view is no line at all.
TEST(Skyline, ACableAcrossTheSkyIsNotTheHorizon) {
  SkylineWorkspace ws;
  for (double cable_roll_deg : {-35.0, 20.0}) {
    cv::Mat scene = knownScene(5.0, 80.0);
    ASSERT_FALSE(scene.empty());
    const double t = cable_roll_deg * core::kPi / 180.0;
    const cv::Point2d foot(319.5 + 120.0 * std::sin(t), 239.5 - 120.0 * std::cos(t)), along(std::cos(t), -std::sin(t));
    cv::line(scene, foot - 700.0 * along, foot + 700.0 * along, cv::Scalar(60, 50, 40), 5, cv::LINE_AA);
    const SkylineResult r = detectSkyline(scene, SkylineParams{}, ws);
    EXPECT_TRUE(r.valid) << cable_roll_deg << " " << skylineStatusName(r.status);
    EXPECT_NEAR(r.roll_deg, 5.0, 0.5) << cable_roll_deg;
    EXPECT_NEAR(r.horizon_offset_px, 80.0, 2.0) << cable_roll_deg;
    // The sky alone behind the same cable.
    cv::Mat sky = knownScene(0.0, 400.0);
    cv::line(sky, foot - 700.0 * along, foot + 700.0 * along, cv::Scalar(60, 50, 40), 5, cv::LINE_AA);
    const SkylineResult blind = detectSkyline(sky, SkylineParams{}, ws);
    EXPECT_FALSE(blind.valid) << cable_roll_deg << " cable in the sky: roll " << blind.roll_deg;
  }
}

// Widths and heights that are no multiple of the vector widths or the grids run the loops'
// scalar tails and the image-edge paths; the line must come out the same as on a full frame.
TEST(Skyline, KnownLineIsRecoveredOnOddSizedImages) {
  struct Row {
    double roll_deg, offset_px;
    int cols, rows;
  };
  const Row rows[] = {{20, 30, 617, 459}, {-35, -40, 603, 471}, {10, 60, 581, 437}};
  SkylineParams params;
  SkylineWorkspace ws;
  for (const Row& row : rows) {
    const cv::Mat full = knownScene(row.roll_deg, row.offset_px);
    ASSERT_FALSE(full.empty());
    const cv::Mat crop = full(cv::Rect(0, 0, row.cols, row.rows));
    // The same line about the crop's centre.
    const double t = row.roll_deg * core::kPi / 180.0;
    const double cx = 0.5 * (row.cols - 1), cy = 0.5 * (row.rows - 1);
    const double offset = row.offset_px + (319.5 - cx) * std::sin(t) + (239.5 - cy) * std::cos(t);
    for (int channels : {3, 1}) {
      cv::Mat image = crop.clone();
      if (channels == 1) cv::cvtColor(crop, image, cv::COLOR_BGR2GRAY);
      const SkylineResult r = detectSkyline(image, params, ws);
      EXPECT_TRUE(r.valid) << row.cols << "x" << row.rows << " " << skylineStatusName(r.status);
      EXPECT_NEAR(r.roll_deg, row.roll_deg, 0.5) << row.cols << "x" << row.rows << " channels " << channels;
      EXPECT_NEAR(r.horizon_offset_px, offset, 2.0) << row.cols << "x" << row.rows << " channels " << channels;
    }
  }
}

void expectNoHorizon(const cv::Mat& image, const char* what) {
  SkylineWorkspace ws;
  const SkylineResult r = detectSkyline(image, SkylineParams{}, ws);
  EXPECT_FALSE(r.valid) << what << ": " << skylineStatusName(r.status) << " roll " << r.roll_deg;
  EXPECT_LT(r.confidence, SkylineParams{}.min_confidence) << what;
}

TEST(Skyline, NoHorizonIsNeverConfident) {
  expectNoHorizon(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(0)), "black");
  expectNoHorizon(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(128)), "grey");
  expectNoHorizon(cv::Mat(480, 640, CV_8UC1, cv::Scalar::all(128)), "grey 8UC1");
  const cv::Mat sea = cv::imread(std::string(MONOALT_DATA_DIR) + "/horizon/horizon_desert_dunes_1.jpg");
  ASSERT_FALSE(sea.empty());
  cv::Mat sky;
  cv::resize(sea(cv::Rect(1500, 0, 2400, 1800)), sky, {640, 480}, 0, 0, cv::INTER_AREA);
  expectNoHorizon(sky, "sky only");
  const cv::Mat farm = cv::imread(std::string(MONOALT_DATA_DIR) + "/textures/aerial_farm_road_nir_1.jpg");
  ASSERT_FALSE(farm.empty());
  cv::Mat ground;
  cv::resize(farm(cv::Rect(0, 0, 2400, 1800)), ground, {640, 480}, 0, 0, cv::INTER_AREA);
  expectNoHorizon(ground, "ground only");
}

/// `image` blended towards uniform grey, keeping `keep` of its contrast, plus sensor noise.
cv::Mat foggy(const cv::Mat& image, double keep, std::uint64_t seed) {
  cv::Mat f, noise(image.size(), CV_32FC3);
  image.convertTo(f, CV_32FC3, keep, (1.0 - keep) * 128.0);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, 2.0);
  f += noise;
  f.convertTo(f, CV_8UC3);
  return f;
}

TEST(Skyline, HeavyFogAndCoveredLensAreNotConfident) {
  const RotatableScene scene = loadScene("horizon_lake_pier_dusk_1.jpg", 0.45);
  ASSERT_FALSE(scene.scaled.empty());
  const cv::Mat view = rotatedView(scene, 10.0);
  expectNoHorizon(foggy(view, 0.05, 1), "heavy fog (5% contrast left)");
  cv::Mat covered(480, 640, CV_8UC3);
  cv::RNG(2).fill(covered, cv::RNG::NORMAL, 10.0, 4.0);
  expectNoHorizon(covered, "lens covered");
  // Thinner fog still shows the horizon where it is.
  SkylineWorkspace ws;
  const SkylineResult clear = detectSkyline(view, SkylineParams{}, ws);
  const SkylineResult thin = detectSkyline(foggy(view, 0.2, 3), SkylineParams{}, ws);
  EXPECT_TRUE(thin.valid) << skylineStatusName(thin.status);
  EXPECT_NEAR(thin.roll_deg, clear.roll_deg, 0.5);
}

// The sun, its glare and saturated clouds in the sky never move the line. On the sea the horizon
// stays found; on the lake at dusk, rolled 30 degrees, the glare's rim covers enough of its faint
// horizon that it is refused (weak_edge): refused, not moved.
TEST(Skyline, SunAndSaturatedCloudsDoNotMoveTheLine) {
  SkylineWorkspace ws;
  struct Case {
    const char* file;
    double centre_row;
    bool refused_at_30;
  };
  for (const Case& c : {Case{"horizon_sea_island_1.jpg", 0.5, false}, Case{"horizon_lake_pier_dusk_1.jpg", 0.45, true}}) {
    const char* file = c.file;
    const RotatableScene scene = loadScene(file, c.centre_row);
    ASSERT_FALSE(scene.scaled.empty());
    for (double applied : {-20.0, 0.0, 30.0}) {
      cv::Mat view = rotatedView(scene, applied);
      const SkylineResult clear = detectSkyline(view, SkylineParams{}, ws);
      ASSERT_TRUE(clear.valid) << file;
      // A point 150 px up the line's normal from the centre is sky in both scenes.
      const double t = clear.roll_deg * core::kPi / 180.0;
      const cv::Point up(static_cast<int>(319.5 - 150.0 * std::sin(t)), static_cast<int>(239.5 - 150.0 * std::cos(t)));
      cv::circle(view, up, 70, cv::Scalar::all(235), cv::FILLED, cv::LINE_AA);  // glare
      cv::circle(view, up, 28, cv::Scalar::all(255), cv::FILLED, cv::LINE_AA);  // sun disc
      cv::ellipse(view, up + cv::Point(170, 40), {90, 30}, 0, 0, 360, cv::Scalar::all(255), cv::FILLED);  // cloud
      cv::ellipse(view, up + cv::Point(-180, 30), {70, 25}, 20, 0, 360, cv::Scalar::all(250), cv::FILLED);
      const SkylineResult sunny = detectSkyline(view, SkylineParams{}, ws);
      if (c.refused_at_30 && applied == 30.0) {
        EXPECT_FALSE(sunny.valid) << file << " " << applied << " (found again: make it a case that must hold)";
        continue;
      }
      EXPECT_TRUE(sunny.valid) << file << " " << applied << " " << skylineStatusName(sunny.status);
      EXPECT_NEAR(sunny.roll_deg, clear.roll_deg, 0.5) << file << " " << applied;
      EXPECT_NEAR(sunny.horizon_offset_px, clear.horizon_offset_px, 2.0) << file << " " << applied;
    }
  }
}

TEST(Skyline, FrameToFramePrecisionUnderSensorNoise) {
  // The same scene with fresh sensor noise (sigma 2 grey levels) on each frame.
  for (const char* file : {"horizon_sea_island_1.jpg", "horizon_lake_pier_dusk_1.jpg"}) {
    const RotatableScene scene = loadScene(file, std::string(file).find("pier") != std::string::npos ? 0.45 : 0.5);
    ASSERT_FALSE(scene.scaled.empty());
    const cv::Mat view = rotatedView(scene, 12.0);
    SkylineWorkspace ws;
    std::vector<double> roll, offset;
    for (int k = 0; k < 30; ++k) {
      const SkylineResult r = detectSkyline(foggy(view, 1.0, 100 + k), SkylineParams{}, ws);
      ASSERT_TRUE(r.valid) << file << " frame " << k;
      roll.push_back(r.roll_deg);
      offset.push_back(r.horizon_offset_px);
    }
    auto stddev = [](const std::vector<double>& v) {
      double m = 0.0, q = 0.0;
      for (double x : v) m += x;
      m /= static_cast<double>(v.size());
      for (double x : v) q += (x - m) * (x - m);
      return std::sqrt(q / static_cast<double>(v.size() - 1));
    };
    const double sr = stddev(roll), so = stddev(offset);
    std::printf("%s: frame-to-frame std roll %.4f deg, offset %.4f px\n", file, sr, so);
    EXPECT_LE(sr, 0.02) << file;
    EXPECT_LE(so, 0.1) << file;
  }
}

// A prior chooses among the detector's candidates and never makes a line. The storm photo holds
// more than one line parallel to the guard rail (its two edges, a field edge below it): told
// where one of the other lines is expected, the detector returns it if it is valid, else what it
// finds without a prior; told of a place where no line is, or of the line it finds anyway, it
// returns what it finds without a prior.
TEST(Skyline, APriorChoosesTheValidCandidateWhereItExpectsTheLineAndNeverMakesOne) {
  const RotatableScene scene = loadScene("horizon_plain_storm_1.jpg", 0.6);
  ASSERT_FALSE(scene.scaled.empty());
  const SkylineParams params;
  SkylineWorkspace ws;
  for (const double roll_deg : {-8.0, 0.0, 5.0, 12.0}) {
    const cv::Mat view = rotatedView(scene, roll_deg);
    const SkylineResult free = detectSkyline(view, params, ws);
    ASSERT_TRUE(free.valid) << roll_deg << " " << skylineStatusName(free.status);
    EXPECT_FALSE(free.from_prior);
    const auto expectFree = [&](const SkylineResult& r, const char* what) {
      EXPECT_FALSE(r.from_prior) << roll_deg << " " << what;
      EXPECT_EQ(r.valid, free.valid) << roll_deg << " " << what;
      EXPECT_EQ(r.roll_deg, free.roll_deg) << roll_deg << " " << what;
      EXPECT_EQ(r.horizon_offset_px, free.horizon_offset_px) << roll_deg << " " << what;
    };
    // The other parallel lines: scored candidates of the same roll, 30 px or more away.
    const std::vector<SkylineCandidate> candidates = ws.candidates_;
    int others = 0, kept = 0;
    for (const SkylineCandidate& c : candidates) {
      if (c.score <= 0.0 || std::abs(c.roll_deg - free.roll_deg) > 1.5 ||
          std::abs(c.offset_px - free.horizon_offset_px) < 30.0) {
        continue;
      }
      ++others;
      const SkylinePrior there{c.roll_deg, c.offset_px, 1.0, 8.0};
      const SkylineResult r = detectSkyline(view, params, ws, &there);
      if (r.from_prior) {
        ++kept;
        EXPECT_TRUE(r.valid) << roll_deg;
        EXPECT_TRUE(there.admits(r.roll_deg, r.horizon_offset_px))
            << roll_deg << ": " << r.roll_deg << " deg " << r.horizon_offset_px << " px";
      } else {
        expectFree(r, "(a candidate there, not valid)");
      }
    }
    EXPECT_GE(others, 1) << roll_deg;
    EXPECT_GE(kept, 1) << roll_deg << ": no other valid line kept of " << others;
    // Where no candidate is (the sky, 150 px above the view's centre), the free result stands.
    const SkylinePrior nowhere{free.roll_deg, -150.0, 1.0, 8.0};
    expectFree(detectSkyline(view, params, ws, &nowhere), "(nowhere)");
    // The line found anyway: the same result.
    const SkylinePrior here{free.roll_deg, free.horizon_offset_px, 1.0, 8.0};
    expectFree(detectSkyline(view, params, ws, &here), "(here)");
  }
}

TEST(Skyline, BadInputIsInvalid) {
  SkylineWorkspace ws;
  EXPECT_EQ(detectSkyline(cv::Mat(), SkylineParams{}, ws).status, SkylineStatus::bad_input);
  EXPECT_EQ(detectSkyline(cv::Mat(480, 640, CV_32F), SkylineParams{}, ws).status, SkylineStatus::bad_input);
  EXPECT_EQ(detectSkyline(cv::Mat(8, 8, CV_8UC1), SkylineParams{}, ws).status, SkylineStatus::bad_input);
}

}  // namespace
}  // namespace monoalt::vision
