// Tests of the altitude filter (SPEC section 3 step 9): noise reduction, ramp tracking, gating.
#include "monoalt/altitude/filter.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace monoalt::altitude {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kT0_s = 1'700'000'000.0;
constexpr double kDt_s = 1.0 / 30.0;  // one frame pair per NTSC frame

FilterParams kalmanParams() {
  FilterParams p;
  p.kind = FilterKind::kalman;
  return p;  // the defaults: 2 m/s^2, 1% sigma, 5-sigma gate, 2 s reset
}

double rms(const std::vector<double>& errors) {
  double sum = 0.0;
  for (const double e : errors) sum += e * e;
  return std::sqrt(sum / static_cast<double>(errors.size()));
}

TEST(AltitudeFilterNone, PassesThrough) {
  AltitudeFilter f(FilterParams{FilterKind::none});
  const FilterOutput out = f.update(kT0_s, 31.25);
  EXPECT_EQ(out.altitude_m, 31.25);
  EXPECT_TRUE(std::isnan(out.climb_rate_mps));
  EXPECT_TRUE(out.accepted);
  const FilterOutput missing = f.update(kT0_s + kDt_s, kNaN);
  EXPECT_TRUE(std::isnan(missing.altitude_m));
  EXPECT_FALSE(missing.accepted);
}

struct MedianRow {
  const char* name;
  std::vector<double> inputs;
  double expected_last_m;
};

TEST(AltitudeFilterMedian5, Rows) {
  const MedianRow rows[] = {
      {"one sample", {30.0}, 30.0},
      {"two samples: mean of both", {30.0, 31.0}, 30.5},
      {"three samples", {30.0, 50.0, 31.0}, 31.0},
      {"four samples: mean of middle two", {30.0, 10.0, 32.0, 50.0}, 31.0},
      {"single spike removed", {30.0, 30.0, 100.0, 30.0, 30.0}, 30.0},
      {"spike as the newest sample", {30.0, 30.0, 30.0, 30.0, 100.0}, 30.0},
      {"window slides: only last five count", {90.0, 90.0, 90.0, 30.0, 31.0, 32.0, 33.0, 34.0},
       32.0},
      {"NaN does not enter", {30.0, kNaN, 40.0}, 35.0},
      {"inf does not enter", {30.0, std::numeric_limits<double>::infinity(), 40.0}, 35.0},
  };
  for (const auto& row : rows) {
    SCOPED_TRACE(row.name);
    AltitudeFilter f(FilterParams{FilterKind::median5});
    FilterOutput out;
    double t = kT0_s;
    for (const double h : row.inputs) out = f.update(t += kDt_s, h);
    EXPECT_DOUBLE_EQ(out.altitude_m, row.expected_last_m);
    EXPECT_TRUE(std::isnan(out.climb_rate_mps));
  }
}

TEST(AltitudeFilterMedian5, NoSamplesIsNaN) {
  AltitudeFilter f(FilterParams{FilterKind::median5});
  const FilterOutput out = f.update(kT0_s, kNaN);
  EXPECT_TRUE(std::isnan(out.altitude_m));
  EXPECT_FALSE(out.accepted);
  f.update(kT0_s, 30.0);
  f.reset();
  EXPECT_TRUE(std::isnan(f.update(kT0_s, kNaN).altitude_m));
}

TEST(AltitudeFilterKalman, FirstMeasurementInitialises) {
  AltitudeFilter f(kalmanParams());
  EXPECT_TRUE(std::isnan(f.update(kT0_s, kNaN).altitude_m));  // nothing to predict from
  const FilterOutput out = f.update(kT0_s, 42.0);
  EXPECT_EQ(out.altitude_m, 42.0);
  EXPECT_EQ(out.climb_rate_mps, 0.0);
  EXPECT_TRUE(out.accepted);
}

TEST(AltitudeFilterKalman, ConstantAltitudeNoiseIsReduced) {
  AltitudeFilter f(kalmanParams());
  std::mt19937 rng(12345);
  std::normal_distribution<double> noise(0.0, 0.3);  // 1% at 30 m, the filter's own model
  const double truth_m = 30.0;
  std::vector<double> raw_err, filt_err;
  for (int i = 0; i < 600; ++i) {
    const double z = truth_m + noise(rng);
    const FilterOutput out = f.update(kT0_s + i * kDt_s, z);
    if (i >= 60) {  // after 2 s of settling
      raw_err.push_back(z - truth_m);
      filt_err.push_back(out.altitude_m - truth_m);
    }
  }
  EXPECT_LT(rms(filt_err), 0.5 * rms(raw_err)) << "raw " << rms(raw_err);
}

TEST(AltitudeFilterKalman, TracksAOneMetrePerSecondClimb) {
  AltitudeFilter f(kalmanParams());
  std::mt19937 rng(777);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::vector<double> lag, rate;
  for (int i = 0; i < 600; ++i) {
    const double t_s = i * kDt_s;
    const double truth_m = 30.0 + 1.0 * t_s;
    const FilterOutput out = f.update(kT0_s + t_s, truth_m + noise(rng));
    if (i >= 150) {  // after 5 s
      EXPECT_TRUE(out.accepted) << i;
      lag.push_back(out.altitude_m - truth_m);
      rate.push_back(out.climb_rate_mps);
    }
  }
  double mean_lag = 0.0, mean_rate = 0.0;
  for (std::size_t i = 0; i < lag.size(); ++i) {
    mean_lag += lag[i] / static_cast<double>(lag.size());
    mean_rate += rate[i] / static_cast<double>(rate.size());
  }
  EXPECT_LT(std::abs(mean_lag), 0.1);  // a constant-velocity model follows a ramp without lag
  EXPECT_NEAR(mean_rate, 1.0, 0.1);
  EXPECT_LT(rms(lag), 0.2);
}

TEST(AltitudeFilterKalman, OutlierSpikeIsGated) {
  AltitudeFilter f(kalmanParams());
  for (int i = 0; i < 90; ++i) f.update(kT0_s + i * kDt_s, 30.0);
  const FilterOutput spike = f.update(kT0_s + 90 * kDt_s, 60.0);  // a mismatch: 100% off
  EXPECT_FALSE(spike.accepted);
  EXPECT_NEAR(spike.altitude_m, 30.0, 0.01);  // prediction only
  const FilterOutput after = f.update(kT0_s + 91 * kDt_s, 30.0);
  EXPECT_TRUE(after.accepted);
  EXPECT_NEAR(after.altitude_m, 30.0, 0.01);
}

TEST(AltitudeFilterKalman, AStartNoMeasurementConfirmsIsNotHeldAgainstTheNext) {
  // The last trial: the first pair of a gusty flight, measured without attitude, read 17.8 m at a
  // true 30 m; the filter held 17.8 m for six frames while every raw value was right (the pitch
  // law acts on the filtered height). One sample cannot out-vote the next: the newer is taken.
  AltitudeFilter f(kalmanParams());
  EXPECT_EQ(f.update(kT0_s, 17.8).altitude_m, 17.8);
  for (int i = 1; i < 10; ++i) {
    const FilterOutput out = f.update(kT0_s + i * kDt_s, 30.0);
    EXPECT_TRUE(out.accepted) << i;
    EXPECT_NEAR(out.altitude_m, 30.0, 0.01) << i;
  }
  // A good start and a spike right after it: the spike passes once (of two samples neither can
  // be told the outlier), and the next good one, agreeing with nothing confirmed, is taken again.
  AltitudeFilter g(kalmanParams());
  g.update(kT0_s, 30.0);
  EXPECT_EQ(g.update(kT0_s + kDt_s, 60.0).altitude_m, 60.0);
  EXPECT_EQ(g.update(kT0_s + 2 * kDt_s, 30.0).altitude_m, 30.0);
  const FilterOutput confirmed = g.update(kT0_s + 3 * kDt_s, 30.0);
  EXPECT_TRUE(confirmed.accepted);
  // Confirmed, the state gates a spike again.
  const FilterOutput spike = g.update(kT0_s + 4 * kDt_s, 60.0);
  EXPECT_FALSE(spike.accepted);
  EXPECT_NEAR(spike.altitude_m, 30.0, 0.01);
}

TEST(AltitudeFilterKalman, SustainedStepReinitialisesAfterFiveRejections) {
  AltitudeFilter f(kalmanParams());
  int i = 0;
  for (; i < 90; ++i) f.update(kT0_s + i * kDt_s, 30.0);
  for (int k = 0; k < 5; ++k, ++i) {
    const FilterOutput out = f.update(kT0_s + i * kDt_s, 45.0);  // flew over a 15 m drop
    EXPECT_FALSE(out.accepted) << k;
    EXPECT_NEAR(out.altitude_m, 30.0, 0.01);
  }
  const FilterOutput out = f.update(kT0_s + i * kDt_s, 45.0);
  EXPECT_TRUE(out.accepted);
  EXPECT_EQ(out.altitude_m, 45.0);
  EXPECT_EQ(out.climb_rate_mps, 0.0);
  ++i;
  EXPECT_TRUE(f.update(kT0_s + i * kDt_s, 45.1).accepted);  // and it tracks from there
}

TEST(AltitudeFilterKalman, NaNReturnsPredictionWithoutCommitting) {
  AltitudeFilter f(kalmanParams());
  int i = 0;
  for (; i < 300; ++i) f.update(kT0_s + i * kDt_s, 30.0 + 2.0 * i * kDt_s);  // climb 2 m/s
  const double t_last_s = kT0_s + (i - 1) * kDt_s;
  const FilterOutput p1 = f.update(t_last_s + 0.5, kNaN);
  EXPECT_FALSE(p1.accepted);
  EXPECT_NEAR(p1.climb_rate_mps, 2.0, 0.05);
  EXPECT_NEAR(p1.altitude_m, 30.0 + 2.0 * ((i - 1) * kDt_s + 0.5), 0.1);
  const FilterOutput p2 = f.update(t_last_s + 0.5, kNaN);
  EXPECT_EQ(p1.altitude_m, p2.altitude_m);  // deterministic, no drift from repeated gaps
}

TEST(AltitudeFilterKalman, RestartsAfterAGap) {
  AltitudeFilter f(kalmanParams());
  int i = 0;
  for (; i < 150; ++i) f.update(kT0_s + i * kDt_s, 30.0);
  // A 3 s gap (> reset_after_s = 2): the next value is trusted on its own, even 20 m away,
  // where without the reset it would be gated out.
  const double t_s = kT0_s + i * kDt_s + 3.0;
  const FilterOutput out = f.update(t_s, 50.0);
  EXPECT_TRUE(out.accepted);
  EXPECT_EQ(out.altitude_m, 50.0);
  EXPECT_EQ(out.climb_rate_mps, 0.0);

  // Only NaN for longer than the reset: the filter forgets and reports nothing.
  AltitudeFilter g(kalmanParams());
  g.update(kT0_s, 30.0);
  EXPECT_FALSE(std::isnan(g.update(kT0_s + 1.0, kNaN).altitude_m));
  EXPECT_TRUE(std::isnan(g.update(kT0_s + 2.5, kNaN).altitude_m));
  EXPECT_TRUE(std::isnan(g.update(kT0_s + 2.6, kNaN).altitude_m));
}

TEST(AltitudeFilterKalman, TimeNotIncreasingNeverBreaksIt) {
  AltitudeFilter f(kalmanParams());
  f.update(kT0_s, 30.0);
  f.update(kT0_s + 0.1, 30.1);
  const double times_s[] = {kT0_s + 0.1, kT0_s + 0.05, kT0_s - 100.0, kNaN, kT0_s + 0.2};
  for (const double t_s : times_s) {
    SCOPED_TRACE(t_s);
    const FilterOutput out = f.update(t_s, 30.05);
    EXPECT_TRUE(std::isfinite(out.altitude_m));
    EXPECT_TRUE(std::isfinite(out.climb_rate_mps));
    EXPECT_NEAR(out.altitude_m, 30.05, 0.2);
  }
  // A NaN time on the very first sample does not wedge the clock either.
  AltitudeFilter g(kalmanParams());
  g.update(kNaN, 30.0);
  for (int i = 1; i <= 60; ++i) {
    EXPECT_TRUE(std::isfinite(g.update(kT0_s + i * kDt_s, 30.0 + 0.5 * i * kDt_s).altitude_m));
  }
  const FilterOutput later = g.update(kT0_s + 61 * kDt_s + 3.0, 80.0);  // reset works again
  EXPECT_EQ(later.altitude_m, 80.0);
}

TEST(AltitudeFilterKalman, ResetForgetsEverything) {
  AltitudeFilter f(kalmanParams());
  for (int i = 0; i < 30; ++i) f.update(kT0_s + i * kDt_s, 30.0);
  f.reset();
  EXPECT_TRUE(std::isnan(f.update(kT0_s + 1.0, kNaN).altitude_m));
  EXPECT_EQ(f.update(kT0_s + 1.0, 70.0).altitude_m, 70.0);
}

TEST(AltitudeFilterKalman, DeterministicRunToRun) {
  auto run = [] {
    AltitudeFilter f(kalmanParams());
    std::vector<double> out;
    for (int i = 0; i < 100; ++i) {
      out.push_back(f.update(kT0_s + i * kDt_s, 30.0 + std::sin(i * 0.1)).altitude_m);
    }
    return out;
  };
  EXPECT_EQ(run(), run());
}

}  // namespace
}  // namespace monoalt::altitude
