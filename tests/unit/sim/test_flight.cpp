// Tests of the flight simulator against its own truth: timing, image geometry, fields, noise, hills, NMEA.
#include "monoalt/sim/flight.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/gps/nmea.hpp"
#include "support/test_data.hpp"

namespace monoalt::sim {
namespace {

// Half-scale photos with twice the ground sample keep the real ground scale at a quarter of
// the texture work.
constexpr double kTextureScale = 0.5;
constexpr double kGroundSample_m = 0.025 / kTextureScale;

const cv::Mat& texture(const char* name = "aerial_island_town_1.jpg") {
  return test::aerialTexture(name, kTextureScale);
}

// For tests that render nothing or only check sizes: spares loading a photograph.
const cv::Mat& smallTexture() {
  static const cv::Mat tex = [] {
    cv::Mat t(64, 64, CV_8UC3);
    cv::RNG(1).fill(t, cv::RNG::UNIFORM, 0, 256);
    return t;
  }();
  return tex;
}

// The geometry tests' defaults: progressive, noise-free, at the photos' real ground scale.
struct Scenario {
  TerrainParams terrain;
  CameraParams camera;
  FlightParams flight;
  GpsNoiseParams gps;
  Scenario() {
    camera.interlaced = false;
    camera.noise_sigma = 0.0;
    flight.ground_sample_m = kGroundSample_m;
  }
  [[nodiscard]] FlightSimulator make(const cv::Mat& tex = texture()) const {
    return FlightSimulator(tex, terrain, camera, flight, gps);
  }
};

cv::Mat greyFloat(const cv::Mat& bgr, cv::Rect roi) {
  cv::Mat grey;
  cv::Mat f;
  cv::cvtColor(bgr(roi), grey, cv::COLOR_BGR2GRAY);
  grey.convertTo(f, CV_64F);
  return f;
}

// Shift s of `cur` relative to `prev` (cur(x) = prev(x - s)) by phase correlation: cv::phaseCorrelate
// finds the peak, but its centroid is pulled toward whole pixels on band-limited images (0.3 px
// at a half-pixel shift, measured), so the fraction comes from a weighted least-squares fit of
// the cross-power spectrum's phase plane, angle(B conj(A)) = -2 pi f.s, at low frequencies,
// after the integer part has been removed by cropping.
cv::Point2d phasePlaneShift(const cv::Mat& prev, const cv::Mat& cur) {
  cv::Mat window;
  cv::createHanningWindow(window, prev.size(), CV_64F);
  cv::Mat a = (prev - cv::mean(prev)[0]).mul(window);
  cv::Mat b = (cur - cv::mean(cur)[0]).mul(window);
  cv::Mat fa, fb;
  cv::dft(a, fa, cv::DFT_COMPLEX_OUTPUT);
  cv::dft(b, fb, cv::DFT_COMPLEX_OUTPUT);
  constexpr double kCutoff = 0.2;  // cycles/px: well inside the band the render's blur passes
  double sxx = 0, sxy = 0, syy = 0, bx = 0, by = 0;
  for (int ky = 0; ky < a.rows; ++ky)
    for (int kx = 0; kx < a.cols; ++kx) {
      const double fx = (kx < a.cols / 2 ? kx : kx - a.cols) / static_cast<double>(a.cols);
      const double fy = (ky < a.rows / 2 ? ky : ky - a.rows) / static_cast<double>(a.rows);
      if ((kx == 0 && ky == 0) || std::hypot(fx, fy) > kCutoff) continue;
      const cv::Vec2d pa = fa.at<cv::Vec2d>(ky, kx);
      const cv::Vec2d pb = fb.at<cv::Vec2d>(ky, kx);
      const double re = pb[0] * pa[0] + pb[1] * pa[1];
      const double im = pb[1] * pa[0] - pb[0] * pa[1];
      const double w = std::hypot(re, im);
      const double phi = std::atan2(im, re);
      const double gx = -2.0 * core::kPi * fx;
      const double gy = -2.0 * core::kPi * fy;
      sxx += w * gx * gx;
      sxy += w * gx * gy;
      syy += w * gy * gy;
      bx += w * gx * phi;
      by += w * gy * phi;
    }
  const double det = sxx * syy - sxy * sxy;
  return {(syy * bx - sxy * by) / det, (sxx * by - sxy * bx) / det};
}

cv::Point2d coarseShift(const cv::Mat& prev, const cv::Mat& cur) {
  cv::Mat window;
  cv::createHanningWindow(window, prev.size(), CV_64F);
  // Copies: OpenCV 4.6's phaseCorrelate multiplies its inputs by the window in place when the
  // size needs no DFT padding (256 does not).
  return cv::phaseCorrelate(prev.clone(), cur.clone(), window);
}

cv::Rect centralRoi(const CameraParams& c, int width = 256, int height = 256) {
  return {static_cast<int>(std::lround(c.cx_px + 0.5)) - width / 2,
          static_cast<int>(std::lround(c.cy_px + 0.5)) - height / 2, width, height};
}

// Shift of `cur` relative to `prev` measured on `roi`: phaseCorrelate for the whole pixels, then
// the phase plane on crops aligned to them (twice, in case the first rounding was off by one).
cv::Point2d measuredShift(const cv::Mat& prev, const cv::Mat& cur, cv::Rect roi) {
  cv::Point2d s = coarseShift(prev(roi), cur(roi));
  for (int pass = 0; pass < 2; ++pass) {
    const cv::Point whole(static_cast<int>(std::lround(s.x)), static_cast<int>(std::lround(s.y)));
    s = cv::Point2d(whole) + phasePlaneShift(prev(roi - whole), cur(roi));
  }
  return s;
}

// SPEC section 2 motion vector of the region: position in the previous frame minus position in
// the current one, i.e. minus the content's shift.
cv::Point2d motionVector(const cv::Mat& prev_bgr, const cv::Mat& cur_bgr, cv::Rect roi) {
  const cv::Rect whole(0, 0, prev_bgr.cols, prev_bgr.rows);
  return -measuredShift(greyFloat(prev_bgr, whole), greyFloat(cur_bgr, whole), roi);
}

double thetaDeg(cv::Point2d uv) {
  return core::wrap360(std::atan2(-uv.y, uv.x) * 180.0 / core::kPi);
}

cv::Point2d expectedUv(const TruthRow& t) {
  const double th = t.direction_true_deg * core::kPi / 180.0;
  return {t.disparity_true_px * std::cos(th), -t.disparity_true_px * std::sin(th)};
}

double angleDiffDeg(double a, double b) {
  double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
  return std::fabs(d);
}

TEST(FlightSimulator, RejectsEmptyTexture) {
  Scenario s;
  EXPECT_THROW(FlightSimulator(cv::Mat(), s.terrain, s.camera, s.flight, s.gps), std::invalid_argument);
}

TEST(FlightSimulator, FrameTimingIsNtsc) {
  Scenario s;
  s.flight.duration_s = 3.0;
  const auto sim = s.make(smallTexture());
  // Frames exposed in [start, start + 3 s): 3 * 29.97 = 89.91, so 90.
  ASSERT_EQ(sim.frameCount(), 90);
  EXPECT_DOUBLE_EQ(sim.frameUtc(0), s.flight.start_utc_s);
  for (int k = 1; k < sim.frameCount(); ++k)
    EXPECT_NEAR(sim.frameUtc(k) - sim.frameUtc(k - 1), core::kNtscFramePeriod_s, 1e-6);
  EXPECT_NEAR(sim.frameUtc(89) - sim.frameUtc(0), 89 * 1001.0 / 30000.0, 1e-6);
  EXPECT_LT(sim.frameUtc(89), s.flight.start_utc_s + s.flight.duration_s);

  // A duration of exactly 30 frame periods holds 30 frames, not 31.
  s.flight.duration_s = 30 * core::kNtscFramePeriod_s;
  EXPECT_EQ(s.make(smallTexture()).frameCount(), 30);

  const cv::Mat img = sim.renderFrame(0);
  EXPECT_EQ(img.size(), cv::Size(640, 480));
  EXPECT_EQ(img.type(), CV_8UC3);
  EXPECT_THROW((void)sim.renderFrame(90), std::out_of_range);
  const TruthRow t0 = sim.truth(0);
  EXPECT_EQ(t0.frame, 0);
  EXPECT_DOUBLE_EQ(t0.utc_s, sim.frameUtc(0));
  EXPECT_TRUE(std::isnan(t0.altitude_true_m) && std::isnan(t0.speed_true_mps) &&
              std::isnan(t0.direction_true_deg) && std::isnan(t0.disparity_true_px));
}

TEST(FlightSimulator, TrajectoryIsCentredAndFollowsTrack) {
  Scenario s;
  s.flight.heading_deg = 30.0;
  s.flight.crab_deg = 10.0;
  s.flight.speed_wobble_mps = 1.5;
  s.flight.speed_wobble_period_s = 2.0;
  const auto sim = s.make(smallTexture());
  const double t0 = s.flight.start_utc_s;
  const cv::Point2d mid = sim.positionAt(t0 + 0.5 * s.flight.duration_s);
  EXPECT_NEAR(mid.x, 0.0, 1e-6);
  EXPECT_NEAR(mid.y, 0.0, 1e-6);
  EXPECT_NEAR(sim.speedAt(t0 + 0.5), 10.0 + 1.5 * std::sin(2.0 * core::kPi * 0.5 / 2.0), 1e-9);

  // Displacement along the track (40 deg from north) by the integral of the speed, here by
  // Simpson's rule.
  const double ta = t0 + 0.3;
  const double tb = t0 + 2.6;
  const int n = 2000;
  double integral = sim.speedAt(ta) + sim.speedAt(tb);
  for (int i = 1; i < n; ++i) integral += (i % 2 ? 4.0 : 2.0) * sim.speedAt(ta + (tb - ta) * i / n);
  integral *= (tb - ta) / (3.0 * n);
  const cv::Point2d d = sim.positionAt(tb) - sim.positionAt(ta);
  EXPECT_NEAR(std::hypot(d.x, d.y), integral, 1e-6);
  EXPECT_NEAR(std::atan2(d.x, d.y) * 180.0 / core::kPi, 40.0, 1e-9);
}

// Flat ground at 30 m, 10 m/s, f = 800, crab 15: the measured image shift between frames is
// the truth's disparity in the truth's direction.
void checkFlatGeometry(double heading_deg, double crab_deg) {
  Scenario s;
  s.flight.altitude_m = 30.0;
  s.flight.speed_mps = 10.0;
  s.flight.heading_deg = heading_deg;
  s.flight.crab_deg = crab_deg;
  const auto sim = s.make();
  for (int k : {1, 44, 89}) {
    SCOPED_TRACE("frame " + std::to_string(k));
    const TruthRow t = sim.truth(k);
    EXPECT_NEAR(t.altitude_true_m, 30.0, 1e-12);
    EXPECT_NEAR(t.direction_true_deg, 90.0 - crab_deg, 1e-12);
    const double tm = 0.5 * (sim.frameUtc(k - 1) + sim.frameUtc(k));
    EXPECT_NEAR(t.speed_true_mps, sim.speedAt(tm), 1e-7);  // tm rounded through UTC here
    const cv::Point2d b = sim.positionAt(sim.frameUtc(k)) - sim.positionAt(sim.frameUtc(k - 1));
    EXPECT_NEAR(t.disparity_true_px, 800.0 * std::hypot(b.x, b.y) / 30.0, 1e-4);

    const cv::Mat prev = sim.renderFrame(k - 1);
    const cv::Mat cur = sim.renderFrame(k);
    const cv::Rect roi = centralRoi(s.camera);
    // cv::phaseCorrelate alone: right to a few tenths, and its sign convention is ours.
    const cv::Point2d coarse = -coarseShift(greyFloat(prev, roi), greyFloat(cur, roi));
    EXPECT_LT(cv::norm(coarse - expectedUv(t)), 0.75);
    const cv::Point2d uv = motionVector(prev, cur, roi);
    EXPECT_LT(uv.y, 0.0) << "ground must move down the image in forward flight";
    EXPECT_NEAR(std::hypot(uv.x, uv.y), t.disparity_true_px, 0.02);
    EXPECT_LT(angleDiffDeg(thetaDeg(uv), t.direction_true_deg), 0.1);
  }
}

TEST(FlightSimulator, FlatImageShiftMatchesTruth) { checkFlatGeometry(0.0, 15.0); }

TEST(FlightSimulator, HeadingTurnsTheGroundNotTheImageMotion) { checkFlatGeometry(123.0, -20.0); }

// With one image pixel per texture pixel, the image at mid-flight is the photo's centre, north
// up for heading 0, and the photo turned so that east is at the image top for heading 90.
TEST(FlightSimulator, TextureIsLaidNorthUpAtTheOrigin) {
  const cv::Mat& tex = texture("aerial_construction_roads_1.jpg");
  ASSERT_EQ(tex.cols % 2, 0);
  ASSERT_EQ(tex.rows % 2, 0);
  Scenario s;
  s.flight.ground_sample_m = s.flight.altitude_m / s.camera.focal_length_px;
  const double tex_cx = 0.5 * (tex.cols - 1);
  const double tex_cy = 0.5 * (tex.rows - 1);
  const cv::Rect tex_roi(static_cast<int>(tex_cx - 127.5), static_cast<int>(tex_cy - 127.5), 256, 256);
  const cv::Mat reference = greyFloat(tex, tex_roi);
  const double mid = s.flight.start_utc_s + 0.5 * s.flight.duration_s;

  s.flight.heading_deg = 0.0;
  const cv::Mat north_up = s.make(tex).renderAt(mid, mid);
  const cv::Mat north_crop = greyFloat(north_up, cv::Rect(192, 112, 256, 256));
  EXPECT_LT(cv::norm(coarseShift(reference, north_crop)), 0.3);
  const cv::Point2d d0 = phasePlaneShift(reference, north_crop);
  EXPECT_NEAR(d0.x, 0.0, 0.02);
  EXPECT_NEAR(d0.y, 0.0, 0.02);
  // At one texture pixel per image pixel the samples fall on texture pixels, so the image is
  // the photo blurred by the optics and anti-aliasing sigma, sqrt(0.7^2 + 0.5^2) px, and not
  // by a sigma half as large again.
  auto madToBlurred = [&](double sigma_px) {
    cv::Mat blurred;
    cv::GaussianBlur(tex, blurred, cv::Size(), sigma_px, sigma_px, cv::BORDER_REFLECT_101);
    return cv::norm(north_up(cv::Rect(192, 112, 256, 256)), blurred(tex_roi), cv::NORM_L1) / (3.0 * 65536.0);
  };
  const double sigma_px = std::hypot(s.camera.blur_sigma_px, 0.5);
  EXPECT_LT(madToBlurred(sigma_px), 0.05);
  EXPECT_GT(madToBlurred(1.5 * sigma_px), 10.0 * madToBlurred(sigma_px) + 0.2);

  s.flight.heading_deg = 90.0;
  cv::Mat east_up = s.make(tex).renderAt(mid, mid);
  cv::Mat turned;
  cv::rotate(east_up, turned, cv::ROTATE_90_CLOCKWISE);  // image top (east) to the right
  const cv::Mat turned_crop = greyFloat(turned, cv::Rect(112, 192, 256, 256));
  EXPECT_LT(cv::norm(coarseShift(reference, turned_crop)), 0.3);
  const cv::Point2d d90 = phasePlaneShift(reference, turned_crop);
  EXPECT_NEAR(d90.x, 0.0, 0.02);
  EXPECT_NEAR(d90.y, 0.0, 0.02);
  // Pixel for pixel too (up to the render's blur), and unturned it does not match at all: the
  // test can tell the orientations apart.
  const double mad_turned = cv::norm(reference, turned_crop, cv::NORM_L1) / 65536.0;
  const double mad_unturned = cv::norm(reference, greyFloat(east_up, cv::Rect(192, 112, 256, 256)), cv::NORM_L1) / 65536.0;
  EXPECT_LT(mad_turned, 3.0);
  EXPECT_GT(mad_unturned, 5.0 * mad_turned);
}

TEST(FlightSimulator, BottomFieldIsExposedOneFieldLater) {
  Scenario s;
  s.camera.interlaced = true;
  const auto sim = s.make();
  const int k = 40;
  const double t = sim.frameUtc(k);
  const double fp = core::kNtscFieldPeriod_s;
  const cv::Mat frame = sim.renderFrame(k);
  const cv::Mat at_top = sim.renderAt(t, t);
  const cv::Mat at_bottom = sim.renderAt(t + fp, t + fp);

  // Rows of each field equal a progressive view at that field's time (to 1 grey level: the
  // two paths round the time through UTC differently, by ~1e-7 s).
  long long exact_even = 0, exact_odd = 0, total = 0;
  for (int y = 0; y < frame.rows; ++y) {
    const cv::Mat& ref = y % 2 == 0 ? at_top : at_bottom;
    cv::Mat diff;
    cv::absdiff(frame.row(y), ref.row(y), diff);
    double max_diff = 0;
    cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
    ASSERT_LE(max_diff, 1.0) << "row " << y;
    const long long same = diff.total() * 3 - cv::countNonZero(diff.reshape(1));
    (y % 2 == 0 ? exact_even : exact_odd) += same;
    total += static_cast<long long>(diff.total() * 3);
  }
  EXPECT_GT(static_cast<double>(exact_even) / static_cast<double>(total / 2), 0.99);
  EXPECT_GT(static_cast<double>(exact_odd) / static_cast<double>(total / 2), 0.99);

  // And the odd rows are displaced from where a progressive frame has them by
  // speed * field period * f / altitude (about 4.5 px): measured on the odd fields.
  auto oddField = [](const cv::Mat& img) {
    cv::Mat field(img.rows / 2, img.cols, img.type());
    for (int y = 0; y < field.rows; ++y) img.row(2 * y + 1).copyTo(field.row(y));
    return field;
  };
  const cv::Point2d b = sim.positionAt(t + fp) - sim.positionAt(t);
  const double expected_px = s.camera.focal_length_px * std::hypot(b.x, b.y) / s.flight.altitude_m;
  EXPECT_NEAR(expected_px, sim.speedAt(t + 0.5 * fp) * fp * 800.0 / 30.0, 1e-4);
  EXPECT_GT(expected_px, 4.0);
  const cv::Rect whole(0, 0, 640, 240);
  const cv::Point2d shift = measuredShift(greyFloat(oddField(at_top), whole), greyFloat(oddField(frame), whole),
                                          cv::Rect(192, 56, 256, 128));
  EXPECT_NEAR(shift.x, 0.0, 0.02);
  EXPECT_NEAR(2.0 * shift.y, expected_px, 0.05);  // field rows are two frame rows

  // Progressive: no field offset at all.
  s.camera.interlaced = false;
  const auto progressive = s.make();
  EXPECT_LE(cv::norm(progressive.renderFrame(k), progressive.renderAt(t, t), cv::NORM_INF), 1.0);
  EXPECT_GT(cv::norm(frame, progressive.renderFrame(k), cv::NORM_INF), 50.0);
}

TEST(FlightSimulator, NoiseHasItsSigmaAndIsSeeded) {
  Scenario s;
  s.camera.interlaced = true;
  const auto clean = s.make();
  s.camera.noise_sigma = 2.0;
  const auto noisy = s.make();
  const cv::Mat a = noisy.renderFrame(7);
  const cv::Mat a_clean = clean.renderFrame(7);
  cv::Mat diff;
  cv::subtract(a, a_clean, diff, cv::noArray(), CV_32F);
  // Saturated pixels would clip the noise: judge only those well inside 0..255.
  cv::Mat unclipped;
  cv::inRange(a_clean.reshape(1), 12, 243, unclipped);
  ASSERT_GT(cv::countNonZero(unclipped), static_cast<int>(a_clean.total()));
  cv::Scalar mean, stddev;
  cv::meanStdDev(diff.reshape(1), mean, stddev, unclipped);
  // Rounding both images adds ~1/12 grey level^2 to the variance: 2.02 expected.
  EXPECT_NEAR(stddev[0], 2.0, 0.06);
  EXPECT_NEAR(mean[0], 0.0, 0.02);

  // Same seed: identical, whatever was rendered before; another frame or seed: different.
  const auto again = s.make();
  (void)again.renderFrame(3);
  EXPECT_EQ(cv::norm(a, again.renderFrame(7), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(a, noisy.renderFrame(8), cv::NORM_L1), 0.0);
  s.flight.seed = 2;
  const cv::Mat other = s.make().renderFrame(7);
  cv::subtract(a, other, diff, cv::noArray(), CV_32F);
  cv::meanStdDev(diff.reshape(1), mean, stddev, unclipped);
  EXPECT_NEAR(stddev[0], 2.0 * std::sqrt(2.0), 0.1);  // two independent noises
}

TEST(Terrain, HillsAreSmoothSeededAndBounded) {
  TerrainParams p;
  p.kind = TerrainKind::hills;
  const Terrain a(p);
  const Terrain b(p);
  p.seed = 2;
  const Terrain c(p);
  double lo = 1e9, hi = -1e9, max_slope = 0, max_diff_seed = 0;
  for (double e = -400; e <= 400; e += 2.5)
    for (double n = -400; n <= 400; n += 2.5) {
      const double h = a.heightAt(e, n);
      ASSERT_EQ(h, b.heightAt(e, n));
      max_diff_seed = std::max(max_diff_seed, std::fabs(h - c.heightAt(e, n)));
      lo = std::min(lo, h);
      hi = std::max(hi, h);
      const double ge = (a.heightAt(e + 0.01, n) - a.heightAt(e - 0.01, n)) / 0.02;
      const double gn = (a.heightAt(e, n + 0.01) - a.heightAt(e, n - 0.01)) / 0.02;
      max_slope = std::max(max_slope, std::hypot(ge, gn));
    }
  EXPECT_LE(hi, p.amplitude_m + 1e-9);
  EXPECT_GE(lo, -p.amplitude_m - 1e-9);
  EXPECT_GT(hi - lo, p.amplitude_m);  // genuinely hilly, not a ripple
  EXPECT_LT(max_slope, 0.6);
  EXPECT_GT(max_slope, 0.05);
  EXPECT_GT(max_diff_seed, 1.0);
  EXPECT_EQ(Terrain(TerrainParams{}).heightAt(12.0, -7.0), 0.0);
}

TEST(FlightSimulator, HillsTruthIsTheDepthAtTheImageCentre) {
  Scenario s;
  s.terrain.kind = TerrainKind::hills;
  s.terrain.seed = 2;  // a seed whose hills the 30 m flight crosses: 3 m of relief under it
  s.flight.crab_deg = 10.0;
  const auto sim = s.make();
  const Terrain terrain(s.terrain);
  double lo = 1e9, hi = -1e9;
  for (int k = 1; k < sim.frameCount(); ++k) {
    const TruthRow t = sim.truth(k);
    const double tm = 0.5 * (sim.frameUtc(k - 1) + sim.frameUtc(k));
    const cv::Point2d p = sim.positionAt(tm);
    ASSERT_NEAR(t.altitude_true_m, 30.0 - terrain.heightAt(p.x, p.y), 1e-6);
    lo = std::min(lo, t.altitude_true_m);
    hi = std::max(hi, t.altitude_true_m);
  }
  EXPECT_GT(hi - lo, 2.0) << "the flight should cross hills";

  // Off-centre the ray meets the ground where D = altitude - h(p + D * offset).
  const double t = sim.frameUtc(20);
  const cv::Point2d p = sim.positionAt(t);
  for (const cv::Point2d px : {cv::Point2d(0, 0), cv::Point2d(639, 0), cv::Point2d(100, 450)}) {
    const double d = sim.depthAt(t, px);
    const cv::Point2d off((px.x - 319.5) / 800.0, -(px.y - 239.5) / 800.0);  // heading 0: east = right
    EXPECT_NEAR(d, 30.0 - terrain.heightAt(p.x + d * off.x, p.y + d * off.y), 1e-6);
    EXPECT_GT(std::fabs(d - sim.depthAt(t, {319.5, 239.5})), 1e-3);
  }

  // The rendered shift at the centre follows the hills' depth, not the flat 30 m.
  int checked = 0;
  double max_hill_effect = 0;
  for (int k = 2; k < sim.frameCount(); k += 11) {
    const TruthRow tr = sim.truth(k);
    const cv::Point2d b = sim.positionAt(sim.frameUtc(k)) - sim.positionAt(sim.frameUtc(k - 1));
    const double flat_px = 800.0 * std::hypot(b.x, b.y) / 30.0;
    max_hill_effect = std::max(max_hill_effect, std::fabs(tr.disparity_true_px / flat_px - 1.0));
    const cv::Point2d uv = motionVector(sim.renderFrame(k - 1), sim.renderFrame(k), centralRoi(s.camera, 128, 128));
    const double measured = std::hypot(uv.x, uv.y);
    EXPECT_NEAR(measured / tr.disparity_true_px, 1.0, 0.01) << "frame " << k;
    EXPECT_LT(angleDiffDeg(thetaDeg(uv), 80.0), 1.0) << "frame " << k;
    ++checked;
  }
  EXPECT_GE(checked, 7);
  EXPECT_GT(max_hill_effect, 0.05);  // so the 1% agreement above says something
}

// --- NMEA -----------------------------------------------------------------------------------

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char ch : s) {
    if (ch == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  out.push_back(cur);
  return out;
}

double nmeaDeg(const std::string& v, const std::string& hemi, int deg_digits) {
  const double deg = std::stod(v.substr(0, static_cast<std::size_t>(deg_digits))) +
                     std::stod(v.substr(static_cast<std::size_t>(deg_digits))) / 60.0;
  return hemi == "S" || hemi == "W" ? -deg : deg;
}

// Local east/north of a lat/lon near the origin from the WGS84 radii of curvature at ellipsoid
// height h: good to ~1e-6 relative over a few hundred metres, independent of the simulator's
// GeographicLib.
cv::Point2d toLocal(double lat, double lon, const FlightParams& f, double h) {
  constexpr double a = 6378137.0;
  constexpr double e2 = 6.69437999014e-3;
  const double phi = f.origin_lat_deg * core::kPi / 180.0;
  const double w = 1.0 - e2 * std::sin(phi) * std::sin(phi);
  const double m = a * (1.0 - e2) / std::pow(w, 1.5) + h;
  const double n = a / std::sqrt(w) + h;
  return {(lon - f.origin_lon_deg) * core::kPi / 180.0 * n * std::cos(phi),
          (lat - f.origin_lat_deg) * core::kPi / 180.0 * m};
}

struct Rmc {
  double utc_s, lat, lon, speed_mps, course_deg;
};

struct ParsedLog {
  std::vector<Rmc> rmc;
  std::vector<double> gga_alt_m;
  std::vector<cv::Point2d> gga_latlon;
  int vtg = 0;
};

ParsedLog parseLog(const std::string& log) {
  ParsedLog out;
  std::istringstream in(log);
  std::string line;
  int lines = 0;
  while (std::getline(in, line)) {
    ++lines;
    EXPECT_FALSE(line.empty());
    EXPECT_EQ(line.back(), '\r') << "CRLF line ends: " << line;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const auto star = line.find('*');
    EXPECT_EQ(line.front(), '$');
    EXPECT_NE(star, std::string::npos);
    EXPECT_EQ(star + 3, line.size());
    unsigned sum = 0;
    for (std::size_t i = 1; i < star; ++i) sum ^= static_cast<unsigned char>(line[i]);
    char hex[3];
    std::snprintf(hex, sizeof hex, "%02X", sum);
    EXPECT_EQ(line.substr(star + 1), hex) << line;
    const auto f = split(line.substr(0, star), ',');
    if (f[0] == "$GPRMC") {
      EXPECT_EQ(f.size(), 13u) << line;
      EXPECT_EQ(f[2], "A");
      EXPECT_EQ(f[12], "A");
      const std::string& hms = f[1];
      const std::string& dmy = f[9];
      const double sod = std::stoi(hms.substr(0, 2)) * 3600.0 + std::stoi(hms.substr(2, 2)) * 60.0 + std::stod(hms.substr(4));
      const double utc = core::utcSeconds(2000 + std::stoi(dmy.substr(4, 2)), std::stoi(dmy.substr(2, 2)),
                                          std::stoi(dmy.substr(0, 2)), sod);
      out.rmc.push_back({utc, nmeaDeg(f[3], f[4], 2), nmeaDeg(f[5], f[6], 3), std::stod(f[7]) * 1852.0 / 3600.0,
                         std::stod(f[8])});
    } else if (f[0] == "$GPGGA") {
      EXPECT_EQ(f.size(), 15u) << line;
      EXPECT_EQ(f[6], "1");
      EXPECT_EQ(f[7], "10");
      EXPECT_EQ(f[8], "0.9");
      out.gga_latlon.emplace_back(nmeaDeg(f[2], f[3], 2), nmeaDeg(f[4], f[5], 3));
      out.gga_alt_m.push_back(std::stod(f[9]));
    } else if (f[0] == "$GPVTG") {
      EXPECT_EQ(f.size(), 10u) << line;
      EXPECT_NEAR(std::stod(f[5]) * 1852.0 / 3600.0, std::stod(f[7]) / 3.6, 1e-3);
      ++out.vtg;
    } else {
      ADD_FAILURE() << "unexpected sentence " << line;
    }
  }
  EXPECT_EQ(lines, static_cast<int>(out.rmc.size() + out.gga_alt_m.size()) + out.vtg);
  return out;
}

TEST(FlightSimulator, NmeaLogIsValidAndNearTheTruth) {
  Scenario s;
  s.flight.heading_deg = 200.0;
  s.flight.crab_deg = 8.0;
  const auto sim = s.make(smallTexture());
  const std::string log = sim.nmeaLog();
  const ParsedLog p = parseLog(log);
  // (3 s + 2 s) at 10 Hz.
  ASSERT_EQ(p.rmc.size(), 50u);
  EXPECT_EQ(p.gga_alt_m.size(), 50u);
  EXPECT_EQ(p.vtg, 50);
  EXPECT_NEAR(p.rmc.front().utc_s, s.flight.start_utc_s - 1.0, 1e-6);
  EXPECT_NEAR(p.rmc.back().utc_s, s.flight.start_utc_s + 3.9, 1e-6);

  const auto truth = sim.trueFixes();
  ASSERT_EQ(truth.size(), 50u);
  const double height_m = s.flight.origin_alt_m + s.flight.altitude_m;
  double sum_sq = 0;
  for (std::size_t i = 0; i < p.rmc.size(); ++i) {
    const Rmc& r = p.rmc[i];
    EXPECT_NEAR(r.utc_s, truth[i].utc_s, 1e-6);
    if (i > 0) {
      EXPECT_NEAR(r.utc_s - p.rmc[i - 1].utc_s, 0.1, 1e-6);
    }
    const double err = r.speed_mps - sim.speedAt(r.utc_s);
    EXPECT_LT(std::fabs(err), 5.0 * s.gps.speed_sigma_mps + 1e-3);
    sum_sq += err * err;
    EXPECT_LT(angleDiffDeg(r.course_deg, 208.0), 5.0 * s.gps.course_sigma_deg + 0.01);
    const cv::Point2d got = toLocal(r.lat, r.lon, s.flight, height_m);
    const cv::Point2d want = sim.positionAt(r.utc_s);
    EXPECT_LT(std::hypot(got.x - want.x, got.y - want.y), 3.0 * s.gps.drift_sigma_m + 0.2);
    EXPECT_NEAR(p.gga_alt_m[i], s.flight.origin_alt_m + s.flight.altitude_m, 3.0 * s.gps.drift_sigma_m + 0.2);
    EXPECT_DOUBLE_EQ(p.gga_latlon[i].x, r.lat);
    EXPECT_DOUBLE_EQ(p.gga_latlon[i].y, r.lon);
  }
  const double speed_rms = std::sqrt(sum_sq / static_cast<double>(p.rmc.size()));
  EXPECT_GT(speed_rms, 0.5 * s.gps.speed_sigma_mps);
  EXPECT_LT(speed_rms, 1.5 * s.gps.speed_sigma_mps);

  EXPECT_EQ(log, s.make(smallTexture()).nmeaLog());
  s.flight.seed = 9;
  EXPECT_NE(log, s.make(smallTexture()).nmeaLog());
}

TEST(FlightSimulator, NoiseFreeNmeaDecodesToTheTrueTrajectory) {
  Scenario s;
  s.flight.start_utc_s = core::utcSeconds(2025, 12, 31, 86399.0 - 1.03);  // crosses midnight
  s.flight.duration_s = 2.0;
  s.flight.heading_deg = 300.0;
  s.flight.crab_deg = -12.0;
  s.gps.drift_sigma_m = 0.0;
  s.gps.white_sigma_m = 0.0;
  s.gps.speed_sigma_mps = 0.0;
  s.gps.course_sigma_deg = 0.0;
  s.gps.write_vtg = false;
  const auto sim = s.make(smallTexture());
  const ParsedLog p = parseLog(sim.nmeaLog());
  ASSERT_EQ(p.rmc.size(), 40u);
  EXPECT_EQ(p.vtg, 0);
  const auto truth = sim.trueFixes();
  ASSERT_EQ(truth.size(), p.rmc.size());
  const double height_m = s.flight.origin_alt_m + s.flight.altitude_m;
  // Epochs on whole tenths of a second, even though the flight starts between them.
  EXPECT_NEAR(p.rmc.front().utc_s, core::utcSeconds(2025, 12, 31, 86397.0), 1e-6);
  EXPECT_NEAR(p.rmc.back().utc_s, core::utcSeconds(2026, 1, 1, 0.9), 1e-6);
  for (std::size_t i = 0; i < p.rmc.size(); ++i) {
    const Rmc& r = p.rmc[i];
    EXPECT_NEAR(r.utc_s, truth[i].utc_s, 1e-6);
    EXPECT_TRUE(truth[i].has_position);
    const cv::Point2d got = toLocal(r.lat, r.lon, s.flight, height_m);
    const cv::Point2d want = sim.positionAt(r.utc_s);
    EXPECT_LT(std::hypot(got.x - want.x, got.y - want.y), 0.01);  // 1e-6 minute is 2 mm
    const cv::Point2d fix = toLocal(truth[i].lat_deg, truth[i].lon_deg, s.flight, height_m);
    EXPECT_LT(std::hypot(fix.x - want.x, fix.y - want.y), 0.001);
    EXPECT_NEAR(r.speed_mps, sim.speedAt(r.utc_s), 3e-4);  // 0.0005 knot
    EXPECT_NEAR(truth[i].speed_mps, sim.speedAt(r.utc_s), 1e-9);
    EXPECT_NEAR(r.course_deg, 288.0, 0.006);
    EXPECT_NEAR(truth[i].course_deg, 288.0, 1e-9);
    EXPECT_NEAR(p.gga_alt_m[i], s.flight.origin_alt_m + s.flight.altitude_m, 0.006);
  }
  // Mid-flight is the origin.
  const double mid = s.flight.start_utc_s + 1.0;
  const cv::Point2d at_mid = sim.positionAt(mid);
  EXPECT_NEAR(at_mid.x, 0.0, 1e-6);
  EXPECT_NEAR(at_mid.y, 0.0, 1e-6);
}

// The project's own reader accepts every line and recovers the epochs: the two were written
// apart, so this pins the format they share.
TEST(FlightSimulator, NmeaLogReadsBackThroughTheGpsReader) {
  Scenario s;
  const auto sim = s.make(smallTexture());
  const gps::NmeaLog log = gps::parseNmea(sim.nmeaLog());
  EXPECT_EQ(log.stats.rejected(), 0u);
  EXPECT_EQ(log.stats.used, 150u);
  const auto truth = sim.trueFixes();
  ASSERT_EQ(log.fixes.size(), truth.size());
  for (std::size_t i = 0; i < truth.size(); ++i) {
    EXPECT_NEAR(log.fixes[i].utc_s, truth[i].utc_s, 1e-3);
    EXPECT_TRUE(log.fixes[i].has_position);
    EXPECT_NEAR(log.fixes[i].speed_mps, truth[i].speed_mps, 5.0 * s.gps.speed_sigma_mps + 1e-3);
    EXPECT_NEAR(log.fixes[i].lat_deg, truth[i].lat_deg, 3e-5);  // ~3 m
    EXPECT_NEAR(log.fixes[i].lon_deg, truth[i].lon_deg, 4e-5);
  }
}

// Issue 14's manoeuvres: a speed ramp (8 -> 15 m/s over the flight), a flat turn, and a receiver
// whose speed and course come late. The path is the integral of speed x track, the ramp's peak
// acceleration pi/2 x 7 m/s / 4 s, and the noise-free log carries the late velocity.
TEST(FlightSimulator, SpeedRampTurnAndLateReceiverSpeed) {
  Scenario s;
  s.flight.duration_s = 4.0;
  s.flight.speed_mps = 8.0;
  s.flight.speed_end_mps = 15.0;
  s.flight.speed_wobble_mps = 0.0;
  s.flight.heading_deg = 30.0;
  s.flight.crab_deg = 5.0;
  s.flight.turn_rate_deg_s = 12.0;
  s.gps.drift_sigma_m = s.gps.white_sigma_m = s.gps.speed_sigma_mps = s.gps.course_sigma_deg = 0.0;
  s.gps.speed_latency_s = 0.2;
  const auto sim = s.make(smallTexture());
  const double t0 = s.flight.start_utc_s;
  EXPECT_NEAR(sim.speedAt(t0 - 0.5), 8.0, 1e-12);
  EXPECT_NEAR(sim.speedAt(t0), 8.0, 1e-12);
  EXPECT_NEAR(sim.speedAt(t0 + 2.0), 11.5, 1e-9);
  EXPECT_NEAR(sim.speedAt(t0 + 4.0), 15.0, 1e-9);
  EXPECT_NEAR(sim.speedAt(t0 + 4.5), 15.0, 1e-12);
  // Differences over 0.05 s: UTC near 1.8e9 s has a step of 0.24 us.
  const double peak = (sim.speedAt(t0 + 2.05) - sim.speedAt(t0 + 1.95)) / 0.1;
  EXPECT_NEAR(peak, core::kPi / 2.0 * 7.0 / 4.0, 2e-3);
  const cv::Point2d mid = sim.positionAt(t0 + 2.0);
  EXPECT_NEAR(cv::norm(mid), 0.0, 1e-9);
  for (const double tau : {-0.7, 0.0, 1.3, 3.1, 4.6}) {
    SCOPED_TRACE("tau " + std::to_string(tau));
    const double h = 0.05;
    const cv::Point2d v = (sim.positionAt(t0 + tau + h) - sim.positionAt(t0 + tau - h)) / (2.0 * h);
    EXPECT_NEAR(cv::norm(v), sim.speedAt(t0 + tau), 2e-3);
    EXPECT_NEAR(angleDiffDeg(std::atan2(v.x, v.y) * 180.0 / core::kPi, 35.0 + 12.0 * tau), 0.0, 0.01);
  }
  // The truth turns with the nose: the direction is still 90 - crab, the yaw rate the turn's.
  const TruthRow t = sim.truth(60);
  EXPECT_NEAR(t.direction_true_deg, 85.0, 0.02);
  EXPECT_NEAR(t.yaw_rate_true_deg_s, 12.0, 1e-9);

  const ParsedLog p = parseLog(sim.nmeaLog());
  ASSERT_EQ(p.rmc.size(), 60u);
  for (const Rmc& r : p.rmc) {
    const double tau = r.utc_s - t0;
    EXPECT_NEAR(r.speed_mps, sim.speedAt(r.utc_s - 0.2), 3e-4);
    EXPECT_LT(angleDiffDeg(r.course_deg, 35.0 + 12.0 * (tau - 0.2)), 0.006);
    const cv::Point2d got = toLocal(r.lat, r.lon, s.flight, s.flight.origin_alt_m + s.flight.altitude_m);
    EXPECT_LT(cv::norm(got - sim.positionAt(r.utc_s)), 0.01) << "the position is at the fix time";
  }
}

}  // namespace
}  // namespace monoalt::sim
