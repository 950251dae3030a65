// Ground speed tests: synthetic straight-line flights with known speed, noise-free and noisy.
#include <gtest/gtest.h>

#include <GeographicLib/Geodesic.hpp>
#include <GeographicLib/LocalCartesian.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/gps/nmea.hpp"
#include "monoalt/sim/flight.hpp"
#include "support/test_data.hpp"

namespace monoalt::gps {
namespace {

const double kStart_s = core::utcSeconds(2024, 5, 1, 10 * 3600.0);
constexpr double kLat0_deg = 48.2175;
constexpr double kLon0_deg = 8.4145;

struct Noise {
  double position_m = 0.0;  // per axis
  double speed_mps = 0.0;
  double course_deg = 0.0;
};

struct Flight {
  std::vector<core::GpsFix> fixes;
  std::vector<double> true_speed_mps;
  std::vector<double> true_course_deg;
};

/// Fixes along one geodesic from (kLat0, kLon0) with azimuth `course0_deg`; the distance flown
/// at time t is `distance(t)`, its derivative `speed(t)`. Receiver speed/course when `receiver`.
Flight flyGeodesic(double course0_deg, double rate_hz, double duration_s,
                   const std::function<double(double)>& distance_m,
                   const std::function<double(double)>& speed_mps, bool receiver, const Noise& noise,
                   unsigned seed) {
  const GeographicLib::Geodesic& geod = GeographicLib::Geodesic::WGS84();
  const GeographicLib::LocalCartesian plane(kLat0_deg, kLon0_deg, 0.0);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  Flight out;
  const int n = static_cast<int>(std::lround(duration_s * rate_hz)) + 1;
  for (int k = 0; k < n; ++k) {
    core::GpsFix f;
    f.utc_s = kStart_s + k / rate_hz;
    // Distance from the stored time, so that time rounding cannot look like a speed error.
    const double t = f.utc_s - kStart_s;
    double lat = 0.0;
    double lon = 0.0;
    double azi2 = 0.0;
    geod.Direct(kLat0_deg, kLon0_deg, course0_deg, distance_m(t), lat, lon, azi2);
    if (noise.position_m > 0.0) {
      double x = 0.0;
      double y = 0.0;
      double z = 0.0;
      plane.Forward(lat, lon, 0.0, x, y, z);
      double h = 0.0;
      plane.Reverse(x + noise.position_m * gauss(rng), y + noise.position_m * gauss(rng), z, lat, lon, h);
    }
    f.has_position = true;
    f.quality = 1;
    f.lat_deg = lat;
    f.lon_deg = lon;
    const double azi = core::wrap360(azi2);
    if (receiver) {
      f.speed_mps = speed_mps(t) + noise.speed_mps * gauss(rng);
      f.course_deg = core::wrap360(azi + noise.course_deg * gauss(rng));
    }
    out.fixes.push_back(f);
    out.true_speed_mps.push_back(speed_mps(t));
    out.true_course_deg.push_back(azi);
  }
  return out;
}

Flight straight(double speed_mps, double course_deg, double rate_hz, double duration_s, bool receiver,
                const Noise& noise = {}, unsigned seed = 1) {
  return flyGeodesic(
      course_deg, rate_hz, duration_s, [=](double t) { return speed_mps * t; },
      [=](double) { return speed_mps; }, receiver, noise, seed);
}

GroundSpeedParams paramsFor(SpeedSource source) {
  GroundSpeedParams p;
  p.source = source;
  return p;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? core::kNaN : v[v.size() / 2];
}

/// |estimate - truth| at the fixes from `first` on.
std::vector<double> errors(const GroundSpeedEstimator& e, const Flight& f, std::size_t first) {
  std::vector<double> out;
  for (std::size_t i = first; i < f.fixes.size(); ++i)
    out.push_back(std::abs(e.speedAtFixes()[i] - f.true_speed_mps[i]));
  return out;
}

double courseError(double a_deg, double b_deg) { return std::abs(std::remainder(a_deg - b_deg, 360.0)); }

TEST(GroundSpeedGeodesic, ExactOnNoiseFreeStraightLine) {
  const Flight f = straight(12.0, 37.0, 10.0, 60.0, false);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::geodesic));
  ASSERT_EQ(e.speedAtFixes().size(), f.fixes.size());
  EXPECT_TRUE(std::isnan(e.speedAtFixes()[0])) << "one fix has no speed";
  for (std::size_t i = 1; i < f.fixes.size(); ++i) {
    ASSERT_NEAR(e.speedAtFixes()[i], 12.0, 12.0 * 1e-6) << "fix " << i;
    const SpeedSample s = e.speedAt(f.fixes[i].utc_s);
    ASSERT_TRUE(s.valid);
    EXPECT_LT(courseError(s.course_deg, f.true_course_deg[i]), 1e-6);
  }
}

TEST(GroundSpeedGeodesic, AveragesOverTheWindowOrUsesThePreviousFix) {
  // 10 m/s, then 14 m/s from t = 5 s.
  const auto distance = [](double t) { return t < 5.0 ? 10.0 * t : 50.0 + 14.0 * (t - 5.0); };
  const auto speed = [](double t) { return t < 5.0 ? 10.0 : 14.0; };
  const Flight f = flyGeodesic(37.0, 10.0, 10.0, distance, speed, false, {}, 1);
  GroundSpeedParams p = paramsFor(SpeedSource::geodesic);
  p.window_s = 0.5;
  const GroundSpeedEstimator windowed(f.fixes, p);
  // At t = 5.3 s the window [4.8, 5.3] holds 0.2 s at 10 m/s and 0.3 s at 14 m/s.
  EXPECT_NEAR(windowed.speedAtFixes()[53], (0.2 * 10.0 + 0.3 * 14.0) / 0.5, 1e-5);
  EXPECT_NEAR(windowed.speedAtFixes()[40], 10.0, 1e-5);
  EXPECT_NEAR(windowed.speedAtFixes()[60], 14.0, 1e-5);
  p.window_s = 0.05;  // shorter than the fix interval: the previous fix is used
  const GroundSpeedEstimator pairwise(f.fixes, p);
  EXPECT_NEAR(pairwise.speedAtFixes()[51], 14.0, 1e-5);
  EXPECT_NEAR(pairwise.speedAtFixes()[50], 10.0, 1e-5);
}

TEST(GroundSpeedGeodesic, SkipsFixesWithoutPosition) {
  Flight f = straight(12.0, 37.0, 1.0, 10.0, false);
  f.fixes[5].has_position = false;
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::geodesic));
  EXPECT_TRUE(std::isnan(e.speedAtFixes()[5]));
  EXPECT_NEAR(e.speedAtFixes()[6], 12.0, 1e-5) << "from fix 4 over 2 s";
}

TEST(GroundSpeedReceiver, PassesThroughAndInterpolates) {
  const Flight f = straight(12.0, 37.0, 10.0, 10.0, true, {0.0, 0.05, 0.5}, 3);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::receiver));
  for (std::size_t i = 0; i < f.fixes.size(); ++i) {
    EXPECT_EQ(e.speedAtFixes()[i], f.fixes[i].speed_mps);
    const SpeedSample s = e.speedAt(f.fixes[i].utc_s);
    ASSERT_TRUE(s.valid);
    EXPECT_EQ(s.speed_mps, f.fixes[i].speed_mps);
    EXPECT_NEAR(s.course_deg, f.fixes[i].course_deg, 1e-9);
    EXPECT_EQ(s.age_s, 0.0);
  }
  const double t = 0.25 * f.fixes[10].utc_s + 0.75 * f.fixes[11].utc_s;
  const SpeedSample s = e.speedAt(t);
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(s.speed_mps, 0.25 * f.fixes[10].speed_mps + 0.75 * f.fixes[11].speed_mps, 1e-6);
  EXPECT_NEAR(s.age_s, 0.075, 1e-6);
  EXPECT_TRUE(s.reason.empty());
}

TEST(GroundSpeedReceiver, CourseTakesTheShortArcThroughNorth) {
  std::vector<core::GpsFix> fixes(2);
  fixes[0].utc_s = kStart_s;
  fixes[0].speed_mps = 10.0;
  fixes[0].course_deg = 350.0;
  fixes[1].utc_s = kStart_s + 1.0;
  fixes[1].speed_mps = 12.0;
  fixes[1].course_deg = 10.0;
  const GroundSpeedEstimator e(fixes, paramsFor(SpeedSource::receiver));
  const SpeedSample mid = e.speedAt(kStart_s + 0.5);
  ASSERT_TRUE(mid.valid);
  EXPECT_NEAR(mid.speed_mps, 11.0, 1e-9);
  EXPECT_NEAR(courseError(mid.course_deg, 0.0), 0.0, 1e-9);
  EXPECT_GE(mid.course_deg, 0.0);
  EXPECT_LT(mid.course_deg, 360.0);
  const SpeedSample quarter = e.speedAt(kStart_s + 0.25);
  EXPECT_NEAR(quarter.course_deg, 355.0, 1e-9);
}

TEST(GroundSpeedStaleness, HoldsThenGoesStaleAndExplainsWhy) {
  const Flight f = straight(12.0, 37.0, 10.0, 5.0, true);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::receiver));
  const double first = f.fixes.front().utc_s;
  const double last = f.fixes.back().utc_s;

  const SpeedSample before = e.speedAt(first - 0.01);
  EXPECT_FALSE(before.valid);
  EXPECT_EQ(before.reason, "no fix before t");
  EXPECT_TRUE(std::isnan(before.speed_mps));

  const SpeedSample held = e.speedAt(last + 0.5);
  ASSERT_TRUE(held.valid);
  EXPECT_EQ(held.speed_mps, f.fixes.back().speed_mps);
  EXPECT_NEAR(held.age_s, 0.5, 1e-6);

  const SpeedSample edge = e.speedAt(last + 1.0);
  EXPECT_TRUE(edge.valid) << "an age of exactly max_age_s is still fresh";

  const SpeedSample stale = e.speedAt(last + 1.3);
  EXPECT_FALSE(stale.valid);
  EXPECT_EQ(stale.reason, "stale (age 1.3 s > 1.0 s)");
  EXPECT_NEAR(stale.age_s, 1.3, 1e-6);
  EXPECT_TRUE(std::isnan(stale.speed_mps));

  EXPECT_FALSE(e.speedAt(core::kNaN).valid);
  const GroundSpeedEstimator empty({}, paramsFor(SpeedSource::fused));
  EXPECT_EQ(empty.speedAt(last).reason, "no fix before t");
}

TEST(GroundSpeedStaleness, AgeCountsFromTheNewestFixWithASpeed) {
  Flight f = straight(12.0, 37.0, 10.0, 5.0, true);
  // The receiver lost its fix for the last 1.5 s: fixes without position or speed.
  for (std::size_t i = f.fixes.size() - 15; i < f.fixes.size(); ++i) {
    f.fixes[i].has_position = false;
    f.fixes[i].speed_mps = core::kNaN;
  }
  for (const SpeedSource source : {SpeedSource::receiver, SpeedSource::fused, SpeedSource::geodesic}) {
    const GroundSpeedEstimator e(f.fixes, paramsFor(source));
    const SpeedSample s = e.speedAt(f.fixes.back().utc_s);
    EXPECT_FALSE(s.valid);
    EXPECT_EQ(s.reason, "stale (age 1.5 s > 1.0 s)");
  }
  std::vector<core::GpsFix> no_speed = f.fixes;
  for (core::GpsFix& x : no_speed) x.speed_mps = core::kNaN;
  const GroundSpeedEstimator receiver(no_speed, paramsFor(SpeedSource::receiver));
  const SpeedSample s = receiver.speedAt(no_speed[10].utc_s);
  EXPECT_FALSE(s.valid);
  EXPECT_EQ(s.reason, "no speed estimate at or before t");
}

TEST(GroundSpeedFused, NoiseFreePositionsOnlyStartFromTheFirstTwoFixes) {
  const Flight f = straight(12.0, 37.0, 10.0, 30.0, false);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::fused));
  EXPECT_TRUE(std::isnan(e.speedAtFixes()[0])) << "no velocity from one position";
  for (std::size_t i = 1; i < f.fixes.size(); ++i) {
    ASSERT_NEAR(e.speedAtFixes()[i], 12.0, 1e-4) << "fix " << i;
    ASSERT_LT(courseError(e.speedAt(f.fixes[i].utc_s).course_deg, f.true_course_deg[i]), 1e-3);
  }
}

TEST(GroundSpeedFused, NoiseFreeWithReceiverStartsFromTheReceiver) {
  const Flight f = straight(12.0, 37.0, 10.0, 30.0, true);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::fused));
  EXPECT_EQ(e.speedAtFixes()[0], 12.0);
  for (std::size_t i = 0; i < f.fixes.size(); ++i)
    ASSERT_NEAR(e.speedAtFixes()[i], 12.0, 1e-4) << "fix " << i;
}

TEST(GroundSpeedFused, BeatsTheReceiverNoiseOnAStraightLine) {
  // 12 m/s at 37 degrees, 10 Hz, 2 m position noise, receiver speed noise 0.05 m/s.
  const Noise noise{2.0, 0.05, 0.5};
  std::vector<double> fused_err;
  std::vector<double> default_err;
  std::vector<double> receiver_err;
  std::vector<double> geodesic_err;
  for (unsigned seed = 1; seed <= 5; ++seed) {
    const Flight f = straight(12.0, 37.0, 10.0, 120.0, true, noise, seed);
    const std::size_t settled = 100;  // 10 s
    // A straight, steady flight: the filter may assume gentle accelerations.
    GroundSpeedParams steady = paramsFor(SpeedSource::fused);
    steady.accel_noise_mps2 = 0.05;
    steady.jerk_noise_mps3 = 0.0;
    steady.snap_noise_mps4 = 0.0;
    for (double x : errors(GroundSpeedEstimator(f.fixes, steady), f, settled)) fused_err.push_back(x);
    for (double x : errors(GroundSpeedEstimator(f.fixes, paramsFor(SpeedSource::fused)), f, settled)) {
      default_err.push_back(x);
    }
    for (double x : errors(GroundSpeedEstimator(f.fixes, paramsFor(SpeedSource::receiver)), f, settled)) {
      receiver_err.push_back(x);
    }
    for (double x : errors(GroundSpeedEstimator(f.fixes, paramsFor(SpeedSource::geodesic)), f, settled)) {
      geodesic_err.push_back(x);
    }
  }
  const double fused = median(fused_err);
  const double defaults = median(default_err);
  const double receiver = median(receiver_err);
  const double geodesic = median(geodesic_err);
  RecordProperty("fused_median_err_mps", std::to_string(fused));
  RecordProperty("default_median_err_mps", std::to_string(defaults));
  // A Gaussian's median |error| is 0.674 sigma: 0.034 m/s for the receiver.
  EXPECT_NEAR(receiver, 0.674 * 0.05, 0.004);
  EXPECT_LT(fused, 0.02);
  EXPECT_LT(fused, 0.6 * receiver);
  EXPECT_LT(defaults, receiver) << "the default tuning must not be worse than the raw receiver";
  // The paper's method, over 0.5 s with 2 m position noise, is far worse: that is why fused exists.
  EXPECT_GT(geodesic, 10.0 * fused);
}

TEST(GroundSpeedFused, FollowsASpeedChange) {
  // 10 m/s, accelerating at 1 m/s^2 from t = 20 s to t = 30 s, then 20 m/s.
  const auto distance = [](double t) {
    if (t < 20.0) return 10.0 * t;
    if (t < 30.0) return 200.0 + 10.0 * (t - 20.0) + 0.5 * (t - 20.0) * (t - 20.0);
    return 350.0 + 20.0 * (t - 30.0);
  };
  const auto speed = [](double t) { return t < 20.0 ? 10.0 : t < 30.0 ? 10.0 + (t - 20.0) : 20.0; };
  const Flight f = flyGeodesic(200.0, 10.0, 50.0, distance, speed, true, {2.0, 0.05, 0.5}, 11);
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::fused));
  double worst = 0.0;
  for (std::size_t i = 10; i < f.fixes.size(); ++i) {
    worst = std::max(worst, std::abs(e.speedAtFixes()[i] - f.true_speed_mps[i]));
  }
  RecordProperty("worst_err_mps", std::to_string(worst));
  EXPECT_LT(worst, 0.25) << "lag through a 1 m/s^2 acceleration with the default tuning";
}

// After the newest fix (every live pair; in replay, past the log's end or where later fixes were
// rejected) the fused speed goes on at its acceleration rather than being held: a trial saw held
// speeds 10-12 % off within gps.max_age_s on a flight accelerating from 8 to 18 m/s.
TEST(GroundSpeedFused, PastTheNewestFixTheSpeedGoesOnAtItsAcceleration) {
  // 8 m/s accelerating at 2 m/s^2; the log stops at t = 3 s (14 m/s).
  const auto distance = [](double t) { return 8.0 * t + t * t; };
  const auto speed = [](double t) { return 8.0 + 2.0 * t; };
  const Flight f = flyGeodesic(200.0, 10.0, 3.0, distance, speed, true, {2.0, 0.05, 0.5}, 11);
  const GroundSpeedEstimator fused(f.fixes, paramsFor(SpeedSource::fused));
  const GroundSpeedEstimator receiver(f.fixes, paramsFor(SpeedSource::receiver));
  const double last = f.fixes.back().utc_s;
  for (const double after_s : {0.05, 0.5, 1.0}) {
    const double truth = speed(last - f.fixes.front().utc_s + after_s);
    const SpeedSample s = fused.speedAt(last + after_s);
    ASSERT_TRUE(s.valid) << after_s;
    EXPECT_LT(std::abs(s.speed_mps / truth - 1.0), 0.01) << after_s << " s after the last fix: " << s.speed_mps;
    // The receiver's speed has no acceleration: held, as before.
    EXPECT_EQ(receiver.speedAt(last + after_s).speed_mps, receiver.speedAt(last).speed_mps);
  }
  EXPECT_GT(std::abs(receiver.speedAt(last + 1.0).speed_mps / speed(last - f.fixes.front().utc_s + 1.0) - 1.0), 0.1);
}

TEST(GroundSpeedFused, AGapLongerThanTwoSecondsRestarts) {
  // 12 m/s at 37 degrees, then silence, then 20 m/s at 90 degrees from the same start point.
  const auto run = [](double gap_s) {
    Flight a = straight(12.0, 37.0, 10.0, 10.0, true);
    const Flight b = straight(20.0, 90.0, 10.0, 10.0, true);
    for (core::GpsFix fix : b.fixes) {
      fix.utc_s += 10.0 + gap_s;
      a.fixes.push_back(fix);
    }
    return a.fixes;
  };
  const std::vector<core::GpsFix> long_gap = run(2.5);
  const GroundSpeedEstimator restarted(long_gap, paramsFor(SpeedSource::fused));
  const std::size_t after = 101;  // first fix after the gap
  EXPECT_NEAR(restarted.speedAtFixes()[after], 20.0, 1e-9) << "a fresh start takes the receiver's velocity";
  EXPECT_NEAR(restarted.speedAt(long_gap[after].utc_s).course_deg, 90.0, 1e-6);

  const std::vector<core::GpsFix> short_gap = run(1.5);
  const GroundSpeedEstimator continued(short_gap, paramsFor(SpeedSource::fused));
  const double blended = continued.speedAtFixes()[after];
  EXPECT_GT(std::abs(blended - 20.0), 0.01) << "within 2 s the filter carries on and blends";
  for (std::size_t i = after; i < short_gap.size(); ++i)
    EXPECT_TRUE(std::isfinite(continued.speedAtFixes()[i]));
}

TEST(GroundSpeedFused, SpeedWithoutCourseAndFixesWithoutPosition) {
  Flight f = straight(12.0, 37.0, 10.0, 20.0, true, {1.0, 0.05, 0.5}, 5);
  for (std::size_t i = 0; i < f.fixes.size(); ++i) {
    if (i % 3 == 0) f.fixes[i].course_deg = core::kNaN;  // speed only
    if (i % 7 == 3) f.fixes[i].has_position = false;     // velocity only
  }
  const GroundSpeedEstimator e(f.fixes, paramsFor(SpeedSource::fused));
  for (std::size_t i = 1; i < f.fixes.size(); ++i) {
    ASSERT_TRUE(std::isfinite(e.speedAtFixes()[i])) << "fix " << i;
  }
  EXPECT_LT(median(errors(e, f, 50)), 0.05);
}

TEST(GroundSpeed, DeterministicAndPure) {
  const Flight f = straight(12.0, 37.0, 10.0, 20.0, true, {2.0, 0.05, 0.5}, 9);
  for (const SpeedSource source : {SpeedSource::geodesic, SpeedSource::receiver, SpeedSource::fused}) {
    const GroundSpeedEstimator a(f.fixes, paramsFor(source));
    const GroundSpeedEstimator b(f.fixes, paramsFor(source));
    ASSERT_EQ(a.speedAtFixes().size(), b.speedAtFixes().size());
    for (std::size_t i = 0; i < a.speedAtFixes().size(); ++i) {
      const double x = a.speedAtFixes()[i];
      const double y = b.speedAtFixes()[i];
      EXPECT_TRUE(x == y || (std::isnan(x) && std::isnan(y)));
    }
    const double t = f.fixes[77].utc_s + 0.03;
    EXPECT_EQ(a.speedAt(t).speed_mps, a.speedAt(t).speed_mps);
    EXPECT_EQ(a.speedAt(t).speed_mps, b.speedAt(t).speed_mps);
  }
}

TEST(GroundSpeed, UnsortedInputIsOrdered) {
  const Flight f = straight(12.0, 37.0, 10.0, 5.0, true);
  std::vector<core::GpsFix> shuffled = f.fixes;
  std::mt19937 rng(4);
  std::shuffle(shuffled.begin(), shuffled.end(), rng);
  shuffled.push_back(f.fixes[3]);  // a duplicate time
  const GroundSpeedEstimator e(shuffled, paramsFor(SpeedSource::receiver));
  ASSERT_EQ(e.fixes().size(), f.fixes.size());
  for (std::size_t i = 1; i < e.fixes().size(); ++i) EXPECT_GT(e.fixes()[i].utc_s, e.fixes()[i - 1].utc_s);
}

bool same(double a, double b) { return a == b || (std::isnan(a) && std::isnan(b)); }

/// speedAt of two estimators, field by field, bit for bit.
void expectSameSample(const GroundSpeedEstimator& live, const GroundSpeedEstimator& built, double t,
                      const std::string& what) {
  const SpeedSample a = live.speedAt(t);
  const SpeedSample b = built.speedAt(t);
  EXPECT_EQ(a.valid, b.valid) << what;
  EXPECT_TRUE(same(a.speed_mps, b.speed_mps)) << what << ": " << a.speed_mps << " vs " << b.speed_mps;
  EXPECT_TRUE(same(a.course_deg, b.course_deg)) << what << ": " << a.course_deg << " vs " << b.course_deg;
  EXPECT_TRUE(same(a.age_s, b.age_s)) << what;
  EXPECT_EQ(a.reason, b.reason) << what;
}

/// A 10 Hz flight with what a live receiver does to it: a speed change, noise, a 3 s outage (the
/// fused filter starts again), epochs reported twice (position first, then with the Doppler
/// velocity), fixes with speed but no course, and fixes without a position.
std::vector<core::GpsFix> liveReports(double duration_s) {
  const Flight f = flyGeodesic(
      70.0, 10.0, duration_s, [](double t) { return 10.0 * t + 0.1 * t * t; }, [](double t) { return 10.0 + 0.2 * t; },
      true, {1.0, 0.05, 0.5}, 21);
  std::vector<core::GpsFix> out;
  for (std::size_t i = 0; i < f.fixes.size(); ++i) {
    core::GpsFix fix = f.fixes[i];
    const double t = fix.utc_s - kStart_s;
    if (t > 10.05 && t < 13.05) continue;  // outage
    if (i % 11 == 3) fix.course_deg = core::kNaN;
    if (i % 13 == 5) {
      fix.has_position = false;
      fix.lat_deg = fix.lon_deg = core::kNaN;
    }
    if (i % 7 == 2) {
      core::GpsFix first = fix;  // the GGA report of the epoch
      first.speed_mps = first.course_deg = core::kNaN;
      out.push_back(first);
    }
    out.push_back(fix);
  }
  return out;
}

/// The fixes a live session holds: the later report of an epoch wins.
void merge(std::vector<core::GpsFix>& held, const core::GpsFix& fix) {
  if (!held.empty() && held.back().utc_s == fix.utc_s) {
    held.back() = fix;
  } else {
    held.push_back(fix);
  }
}

TEST(GroundSpeedLive, AddingFixesEqualsBuildingFromThemAfterEveryFix) {
  const std::vector<core::GpsFix> reports = liveReports(20.0);
  GroundSpeedParams smooth = paramsFor(SpeedSource::fused);
  smooth.manoeuvre_snap_noise_mps4 = 0.0;
  for (const GroundSpeedParams& params :
       {paramsFor(SpeedSource::fused), smooth, paramsFor(SpeedSource::geodesic), paramsFor(SpeedSource::receiver)}) {
    GroundSpeedEstimator live({}, params);
    std::vector<core::GpsFix> held;
    for (std::size_t k = 0; k < reports.size(); ++k) {
      live.add(reports[k]);
      merge(held, reports[k]);
      const GroundSpeedEstimator built(held, params);
      ASSERT_EQ(live.speedAtFixes().size(), built.speedAtFixes().size());
      for (std::size_t i = 0; i < held.size(); ++i) {
        ASSERT_TRUE(same(live.speedAtFixes()[i], built.speedAtFixes()[i]))
            << "source " << static_cast<int>(params.source) << ", report " << k << ", fix " << i;
      }
      // Where the pipeline asks: between the two newest fixes and after the newest.
      const double newest = held.back().utc_s;
      for (const double t : {newest - 0.07, newest - 0.0001, newest, newest + 0.05, newest + 0.5}) {
        expectSameSample(live, built, t, "report " + std::to_string(k));
      }
    }
  }
}

TEST(GroundSpeedLive, ForgettingOldFixesKeepsTheNewestEstimatesOfTheWholeFlight) {
  // 200 s of fixes, the live model keeping the last 60 s: every estimate is the one the whole
  // flight gives (replay), at the fix when it came and at the times a pair asks after it.
  const std::vector<core::GpsFix> reports = liveReports(200.0);
  for (const SpeedSource source : {SpeedSource::fused, SpeedSource::geodesic}) {
    std::vector<core::GpsFix> held;
    for (const core::GpsFix& r : reports) merge(held, r);
    const GroundSpeedEstimator whole(held, paramsFor(source));
    GroundSpeedEstimator live({}, paramsFor(source));
    std::size_t fix = 0;  // index in `whole` of live's newest fix
    for (std::size_t k = 0; k < reports.size(); ++k) {
      live.add(reports[k]);
      live.forgetBefore(reports[k].utc_s - 60.0);
      while (whole.fixes()[fix].utc_s < reports[k].utc_s) ++fix;
      // The whole flight has an epoch's later report only.
      if (k + 1 < reports.size() && reports[k + 1].utc_s == reports[k].utc_s) continue;
      ASSERT_TRUE(same(live.speedAtFixes().back(), whole.speedAtFixes()[fix])) << "report " << k;
      ASSERT_GE(live.fixes().front().utc_s, reports[k].utc_s - 60.0);
      ASSERT_LT(live.fixes().size(), 620u);
      // Up to a newest fix with an estimate (after it, the whole flight also knows the next one).
      if (fix > 0 && std::isfinite(live.speedAtFixes().back())) {
        expectSameSample(live, whole, 0.5 * (whole.fixes()[fix - 1].utc_s + reports[k].utc_s),
                         "mid, report " + std::to_string(k));
      }
    }
    EXPECT_GT(live.fixes().size(), 580u);
    EXPECT_EQ(live.speedAt(reports.front().utc_s).reason, "no fix before t");
  }
}

TEST(GroundSpeedLive, AFixOutOfOrderIsSortedIn) {
  const std::vector<core::GpsFix> reports = liveReports(6.0);
  GroundSpeedEstimator live({}, paramsFor(SpeedSource::fused));
  std::vector<core::GpsFix> held;
  for (const core::GpsFix& r : reports) {
    if (&r == &reports[30]) continue;
    live.add(r);
    merge(held, r);
  }
  live.add(reports[30]);
  held.push_back(reports[30]);
  const GroundSpeedEstimator built(held, paramsFor(SpeedSource::fused));
  ASSERT_EQ(live.fixes().size(), built.fixes().size());
  for (std::size_t i = 0; i < built.fixes().size(); ++i) {
    ASSERT_EQ(live.fixes()[i].utc_s, built.fixes()[i].utc_s);
    ASSERT_TRUE(same(live.speedAtFixes()[i], built.speedAtFixes()[i])) << "fix " << i;
  }
  // And it carries on from there as a build would.
  core::GpsFix next = reports.back();
  next.utc_s += 0.1;
  live.add(next);
  held.push_back(next);
  expectSameSample(live, GroundSpeedEstimator(held, paramsFor(SpeedSource::fused)), next.utc_s - 0.05, "next");
}

TEST(GroundSpeedRealLog, FusedAgreesWithTheGarminReceiver) {
  // 2 s fixes with gaps of up to 16 s: the filter restarts at every long gap.
  const NmeaLog log =
      parseNmea(test::readFile(test::dataPath("nmea/nmea_car_garmin_geko301_regensburg.nmea")));
  const GroundSpeedEstimator fused(log.fixes, paramsFor(SpeedSource::fused));
  const GroundSpeedEstimator receiver(log.fixes, paramsFor(SpeedSource::receiver));
  std::vector<double> diff;
  for (std::size_t i = 0; i < log.fixes.size(); ++i) {
    const double a = fused.speedAtFixes()[i];
    const double b = receiver.speedAtFixes()[i];
    if (std::isfinite(a) && std::isfinite(b)) diff.push_back(std::abs(a - b));
  }
  ASSERT_GT(diff.size(), 700u);
  // The receiver prints 0.1 kn (0.05 m/s); a car's speed changes by metres per second between
  // 2 s fixes, so the filter smooths more than that, but not much.
  EXPECT_LT(median(diff), 0.3);
}

// --- Simulated flights (the project's simulator, SPEC section 10) ---------------------------

struct SimErrors {
  std::vector<double> rel;  // |estimate - truth| / truth at frame-pair mid-times
  int invalid = 0;
};

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return core::kNaN;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::min<double>(q * static_cast<double>(v.size()), static_cast<double>(v.size() - 1)));
  return v[i];
}

// Issue 14, item 6: on every real log of data/nmea (copies of ../shared/data), the speed the three
// sources give at the fix times against the receiver's own speed over ground, over the epochs
// where the receiver says it moves (> 0.5 kn) and, for the static log, over all. The table is
// quoted in docs/accuracy.md.
struct RealLogRow {
  const char* log;
  const char* what;
};

TEST(GroundSpeedRealLog, ThreeSourcesAgainstTheReceiversSpeed) {
  constexpr double kMoving_mps = 0.5 * 1852.0 / 3600.0;
  std::printf("  %-40s | epochs | receiver med | fused - receiver med / p95 | geodesic - receiver med / p95 | "
              "smooth only (m/s)\n",
              "log");
  for (const RealLogRow& row : {RealLogRow{"nmea_boat_bandg_zeus9.log", "boat, 1 Hz"},
                                RealLogRow{"nmea_car_garmin_geko301_regensburg.nmea", "car, 0.5 Hz, gaps"},
                                RealLogRow{"nmea_car_ublox8_navilock_nl8002u.log", "car, 9 epochs"},
                                RealLogRow{"nmea_static_ublox_neo_m9n.log", "static, 1 Hz"}}) {
    SCOPED_TRACE(row.log);
    const NmeaLog log = parseNmea(test::readFile(test::dataPath(std::string("nmea/") + row.log)));
    const GroundSpeedEstimator fused(log.fixes, paramsFor(SpeedSource::fused));
    const GroundSpeedEstimator receiver(log.fixes, paramsFor(SpeedSource::receiver));
    const GroundSpeedEstimator geodesic(log.fixes, paramsFor(SpeedSource::geodesic));
    const bool stationary = std::string(row.log).find("static") != std::string::npos;
    GroundSpeedParams smooth = paramsFor(SpeedSource::fused);
    smooth.manoeuvre_snap_noise_mps4 = 0.0;
    const GroundSpeedEstimator before(log.fixes, smooth);
    std::vector<double> rx, fused_diff, geodesic_diff, before_diff;
    for (const core::GpsFix& f : log.fixes) {
      const SpeedSample r = receiver.speedAt(f.utc_s);
      const SpeedSample a = fused.speedAt(f.utc_s);
      const SpeedSample g = geodesic.speedAt(f.utc_s);
      if (!r.valid || !a.valid || !g.valid || (!stationary && r.speed_mps <= kMoving_mps)) continue;
      rx.push_back(r.speed_mps);
      fused_diff.push_back(std::abs(a.speed_mps - r.speed_mps));
      geodesic_diff.push_back(std::abs(g.speed_mps - r.speed_mps));
      before_diff.push_back(std::abs(before.speedAt(f.utc_s).speed_mps - r.speed_mps));
    }
    ASSERT_GE(rx.size(), 5u);
    const double f50 = quantile(fused_diff, 0.5), g50 = quantile(geodesic_diff, 0.5);
    std::printf("  %-40s | %6zu | %8.3f m/s | %10.3f / %6.3f          | %13.3f / %6.3f           | %.3f / %.3f\n",
                row.log, rx.size(), quantile(rx, 0.5), f50, quantile(fused_diff, 0.95), g50,
                quantile(geodesic_diff, 0.95), quantile(before_diff, 0.5), quantile(before_diff, 0.95));
    // Moving, the fused speed follows the Doppler speed closer than the positions' differences do.
    // Standing still, every |velocity| is biased up by the noise of its two components, the
    // fused one (speed and course as a vector) as much as the geodesic one.
    if (!stationary) {
      EXPECT_LE(f50, g50) << row.what;
    }
  }
}

sim::FlightSimulator simulatedFlight(double speed_mps, std::uint64_t seed, double duration_s) {
  const cv::Mat texture(64, 64, CV_8UC3, cv::Scalar(100, 100, 100));
  sim::FlightParams flight;
  flight.speed_mps = speed_mps;
  flight.duration_s = duration_s;
  flight.seed = seed;
  flight.heading_deg = core::wrap360(47.0 * static_cast<double>(seed));
  flight.crab_deg = 5.0 * static_cast<double>(seed % 5) - 10.0;
  return sim::FlightSimulator(texture, {}, {}, flight, {});
}

/// Speed errors at the frame-pair mid-times after the first 2 s of the flight.
void addSimErrors(const sim::FlightSimulator& flight, const std::vector<core::GpsFix>& fixes,
                  const GroundSpeedParams& params, double start_s, double duration_s, SimErrors& out) {
  const GroundSpeedEstimator e(fixes, params);
  constexpr double kFrame_s = 1001.0 / 30000.0;
  for (int k = 0;; ++k) {
    const double t = start_s + 2.0 + (k + 0.5) * kFrame_s;
    if (t > start_s + duration_s) break;
    const SpeedSample s = e.speedAt(t);
    if (!s.valid) {
      ++out.invalid;
      continue;
    }
    const double truth = flight.speedAt(t);
    out.rel.push_back(std::abs(s.speed_mps - truth) / truth);
  }
}

struct SimCase {
  double speed_mps;
  std::uint64_t seed;
  sim::FlightSimulator flight;
  std::vector<core::GpsFix> fixes;
};

const std::vector<SimCase>& simCases() {
  static const std::vector<SimCase> cases = [] {
    std::vector<SimCase> out;
    for (const double speed : {8.0, 10.0, 12.0, 15.0}) {
      for (std::uint64_t seed = 1; seed <= 6; ++seed) {
        sim::FlightSimulator f = simulatedFlight(speed, seed, 20.0);
        std::vector<core::GpsFix> fixes = parseNmea(f.nmeaLog()).fixes;
        out.push_back({speed, seed, std::move(f), std::move(fixes)});
      }
    }
    return out;
  }();
  return cases;
}

constexpr double kSimStart_s = 1780000000.0;  // FlightParams' default start_utc_s

SimErrors simErrors(const GroundSpeedParams& params, double speed_mps) {
  SimErrors out;
  for (const SimCase& c : simCases()) {
    if (speed_mps > 0.0 && c.speed_mps != speed_mps) continue;
    addSimErrors(c.flight, c.fixes, params, kSimStart_s, 20.0, out);
  }
  return out;
}

TEST(GroundSpeedSimulated, FusedIsTheBestSourceOnSimulatedFlights) {
  // 24 flights of 20 s (8-15 m/s, 6 seeds each, various tracks) from the project's simulator:
  // 10 Hz fixes with 1 m of slow drift and 0.02 m of white jitter, Doppler speed 0.05 m/s, a
  // 0.3 m/s speed wobble over 7 s. Errors at the frame-pair mid-times after the first 2 s.
  const auto fused = paramsFor(SpeedSource::fused);
  const auto receiver = paramsFor(SpeedSource::receiver);
  const auto geodesic = paramsFor(SpeedSource::geodesic);
  std::printf("  speed   |    fused med / p95 %%  |  receiver med / p95 %% |  geodesic med / p95 %%\n");
  for (const double v : {8.0, 10.0, 12.0, 15.0, 0.0}) {
    const SimErrors f = simErrors(fused, v);
    const SimErrors r = simErrors(receiver, v);
    const SimErrors g = simErrors(geodesic, v);
    EXPECT_EQ(f.invalid, 0);
    ASSERT_GT(f.rel.size(), 500u);
    const double f50 = quantile(f.rel, 0.5);
    const double f95 = quantile(f.rel, 0.95);
    const double r50 = quantile(r.rel, 0.5);
    const double g50 = quantile(g.rel, 0.5);
    std::printf("  %-7s |  %8.3f / %6.3f     |  %8.3f / %6.3f     |  %8.3f / %6.3f\n",
                v > 0.0 ? (std::to_string(static_cast<int>(v)) + " m/s").c_str() : "all", 100.0 * f50,
                100.0 * f95, 100.0 * r50, 100.0 * quantile(r.rel, 0.95), 100.0 * g50,
                100.0 * quantile(g.rel, 0.95));
    const std::string tag = v > 0.0 ? std::to_string(static_cast<int>(v)) : "all";
    RecordProperty("fused_median_pct_" + tag, std::to_string(100.0 * f50));
    RecordProperty("fused_p95_pct_" + tag, std::to_string(100.0 * f95));
    EXPECT_LT(f50, 0.7 * r50) << "fused against the receiver, " << tag;
    EXPECT_LT(f50, 0.7 * g50) << "fused against the paper's geodesic speed, " << tag;
    if (v > 0.0) {
      // The error is about constant in m/s (it is the GPS's noise), so relative to the speed it
      // shrinks as the speed grows: about 0.0175 m/s median and 0.05 m/s p95.
      EXPECT_LT(f50 * v, 0.020) << tag;
      EXPECT_LT(f95 * v, 0.055) << tag;
    } else {
      EXPECT_LT(f50, 0.0017);
      EXPECT_LT(f95, 0.0052);
    }
  }
}


// --- Manoeuvres (issue 14): accelerating, decelerating, turning, dropouts, noisy receivers ----

struct Regime {
  const char* name;
  double speed_mps;
  double speed_end_mps;  ///< NaN: constant speed (plus the simulator's default wobble)
  double turn_rate_deg_s;
  sim::GpsNoiseParams gps;
  /// Epochs dropped, by time since the flight's start (s): dropouts and outages.
  std::function<bool(double)> dropped = [](double) { return false; };
  GroundSpeedParams tuning = {};  ///< the fused filter's settings for this receiver
  double max_median = 1.0;        ///< a bound of its own on fused's median relative error
};

constexpr double kManoeuvre_s = 4.0;  // the flight: 8 -> 15 m/s over 4 s

sim::GpsNoiseParams noisyReceiver() {
  sim::GpsNoiseParams g;
  g.white_sigma_m = 0.3;
  g.speed_sigma_mps = 0.15;
  g.course_sigma_deg = 1.0;
  return g;
}

sim::GpsNoiseParams lateReceiver() {
  sim::GpsNoiseParams g;
  g.speed_latency_s = 0.1;
  return g;
}

GroundSpeedParams withLatency(double latency_s) {
  GroundSpeedParams p;
  p.speed_latency_s = latency_s;
  return p;
}

const std::vector<Regime>& regimes() {
  static const std::vector<Regime> out = {
      {"constant 10", 10.0, core::kNaN, 0.0, {}},
      {"accel 8-15", 8.0, 15.0, 0.0, {}, {}, {}, 0.003},  // issue 14's target: median <= 0.3 %
      {"decel 15-8", 15.0, 8.0, 0.0, {}},
      {"accel 8-20", 8.0, 20.0, 0.0, {}},  // 4.7 m/s2 peak: beyond the 3 m/s2 asked for
      {"turn 20 deg/s", 12.0, core::kNaN, 20.0, {}},
      {"turn + accel", 8.0, 15.0, -15.0, {}},
      {"accel, dropouts", 8.0, 15.0, 0.0, {}, [](double t) { return std::fmod(t + 10.0, 0.7) < 0.25; }},
      {"accel, 0.9 s outage", 8.0, 15.0, 0.0, {}, [](double t) { return t > 1.0 && t < 1.9; }},
      {"noisy receiver", 8.0, 15.0, 0.0, noisyReceiver()},
      {"late receiver 0.1 s", 8.0, 15.0, 0.0, lateReceiver(), {}, withLatency(0.1)},
  };
  return out;
}

struct RegimeErrors {
  std::vector<double> fused, receiver, geodesic;
  int invalid = 0;
};

RegimeErrors regimeErrors(const Regime& r, const GroundSpeedParams& fused_params) {
  RegimeErrors out;
  for (std::uint64_t seed = 1; seed <= 6; ++seed) {
    const cv::Mat texture(64, 64, CV_8UC3, cv::Scalar(100, 100, 100));
    sim::FlightParams flight;
    flight.speed_mps = r.speed_mps;
    flight.speed_end_mps = r.speed_end_mps;
    flight.turn_rate_deg_s = r.turn_rate_deg_s;
    if (std::isfinite(r.speed_end_mps)) flight.speed_wobble_mps = 0.0;
    flight.duration_s = kManoeuvre_s;
    flight.seed = seed;
    flight.heading_deg = core::wrap360(47.0 * static_cast<double>(seed));
    const sim::FlightSimulator sim(texture, {}, {}, flight, r.gps);
    std::vector<core::GpsFix> fixes = parseNmea(sim.nmeaLog()).fixes;
    if (r.dropped) std::erase_if(fixes, [&](const core::GpsFix& f) { return r.dropped(f.utc_s - flight.start_utc_s); });
    SimErrors f, rx, g;
    addSimErrors(sim, fixes, fused_params, flight.start_utc_s - 2.0, kManoeuvre_s + 2.0, f);
    addSimErrors(sim, fixes, paramsFor(SpeedSource::receiver), flight.start_utc_s - 2.0, kManoeuvre_s + 2.0, rx);
    addSimErrors(sim, fixes, paramsFor(SpeedSource::geodesic), flight.start_utc_s - 2.0, kManoeuvre_s + 2.0, g);
    out.fused.insert(out.fused.end(), f.rel.begin(), f.rel.end());
    out.receiver.insert(out.receiver.end(), rx.rel.begin(), rx.rel.end());
    out.geodesic.insert(out.geodesic.end(), g.rel.begin(), g.rel.end());
    out.invalid += f.invalid;
  }
  return out;
}

TEST(GroundSpeedSimulated, FusedIsNeverWorseThanTheBetterSourceInAnyManoeuvre) {
  // Six 4 s flights per row from the project's simulator (10 Hz fixes, 1 m slow drift, 0.02 m
  // jitter, Doppler 0.05 m/s unless said), errors at the frame-pair mid-times of the flight.
  // "smooth only" is the fused filter before issue 14 (gps.manoeuvre_snap_noise_mps4 = 0).
  std::printf("  %-20s |   fused med / p95 %%  | receiver med / p95 %% | geodesic med / p95 %% | smooth only\n",
              "flight");
  for (const Regime& r : regimes()) {
    GroundSpeedParams fused = r.tuning;
    fused.source = SpeedSource::fused;
    const RegimeErrors e = regimeErrors(r, fused);
    GroundSpeedParams smooth = fused;
    smooth.manoeuvre_snap_noise_mps4 = 0.0;
    const RegimeErrors before = regimeErrors(r, smooth);
    const double f50 = quantile(e.fused, 0.5), f95 = quantile(e.fused, 0.95);
    const double r50 = quantile(e.receiver, 0.5), r95 = quantile(e.receiver, 0.95);
    const double g50 = quantile(e.geodesic, 0.5), g95 = quantile(e.geodesic, 0.95);
    std::printf("  %-20s |  %7.3f / %6.3f     |  %7.3f / %6.3f     |  %7.3f / %6.3f     | %6.3f / %6.3f\n", r.name,
                100 * f50, 100 * f95, 100 * r50, 100 * r95, 100 * g50, 100 * g95, 100 * quantile(before.fused, 0.5),
                100 * quantile(before.fused, 0.95));
    EXPECT_LE(f50, r.max_median) << r.name;
    EXPECT_EQ(e.invalid, 0) << r.name;
    ASSERT_GT(e.fused.size(), 600u) << r.name;
    EXPECT_LE(f50, std::min(r50, g50)) << r.name;
    EXPECT_LE(f95, std::min(r95, g95)) << r.name;
  }
}

}  // namespace
}  // namespace monoalt::gps
