// Ground speed from GPS fixes, at any time: geodesic (the paper), receiver, or fused (default).
#pragma once

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::gps {

enum class SpeedSource { geodesic, receiver, fused };

struct GroundSpeedParams {
  SpeedSource source = SpeedSource::fused;
  double window_s = 0.5;        ///< geodesic: sliding window length (paper's method)
  double max_age_s = 1.0;       ///< a speed whose newest fix is older than this is stale
  // fused: Kalman filter in a local tangent plane, state per axis = position, velocity,
  // acceleration and jerk of the fixes, plus the velocity of their slow drift (learned against
  // the receiver's Doppler speed and course, which see the true velocity). Causal. Two of them,
  // smooth and agile, run as interacting multiple models (manoeuvre_* below).
  double accel_noise_mps2 = 0.01;   ///< process noise, white acceleration spectral density sqrt
  double position_sigma_m = 2.0;    ///< per-axis position measurement sigma (epoch to epoch); the
                                    ///< starting value when adapt_position_sigma
  double speed_sigma_mps = 0.05;    ///< receiver speed-over-ground sigma
  double course_sigma_deg = 0.5;    ///< receiver course sigma (at speed)
  double jerk_noise_mps3 = 0.0;     ///< process noise, white jerk spectral density sqrt
  double snap_noise_mps4 = 0.2;     ///< process noise, white snap (a jerk state when > 0)
  /// Learn the epoch-to-epoch position sigma from the scatter of the fixes (third differences of
  /// evenly spaced positions, blind to any motion of constant acceleration), never below
  /// position_sigma_min_m; position_sigma_m is used until enough fixes are seen, or always if off.
  bool adapt_position_sigma = true;
  double position_sigma_min_m = 0.005;
  /// The position error's slow wander, seen as a velocity bias of the positions (per axis): its
  /// sigma and correlation time (first-order Gauss-Markov). The receiver's Doppler speed observes it.
  double drift_rate_sigma_mps = 0.03;
  double drift_rate_time_s = 120.0;
  /// The receiver's speed and course are this long older than its fix (its position): each is
  /// compared with the filter's velocity at the time it is valid.
  double speed_latency_s = 0.0;
  /// A second, agile model for manoeuvres (speed changes, turns) beside the smooth one above, the
  /// two run as interacting multiple models: its white-snap density. 0: the smooth model alone
  /// (the rule before issue 14).
  double manoeuvre_snap_noise_mps4 = 1.5;
  /// How often the flight is taken to switch between steady and manoeuvring, per second.
  double manoeuvre_switch_rate_hz = 0.02;
};

struct SpeedSample {
  bool valid = false;
  double speed_mps = core::kNaN;
  double course_deg = core::kNaN;  ///< track over ground, true north, [0, 360)
  double age_s = core::kNaN;       ///< t minus the time of the newest fix at or before t
  std::string reason;              ///< why invalid: "no fix", "stale (age 1.3 s)", ...
};

/// Precomputes per-fix speed estimates once, then answers speedAt(t) by linear interpolation
/// between the two fixes bracketing t (holding the last one up to max_age_s after it).
/// Every source is causal (a fix's estimate depends on it and the fixes before it only), so replay
/// equals what a live run would see, and a live run extends the estimator fix by fix (add) at the
/// cost of one step each, with the very results of a build from all its fixes.
class GroundSpeedEstimator {
public:
  GroundSpeedEstimator(std::vector<core::GpsFix> fixes, GroundSpeedParams params);
  GroundSpeedEstimator(const GroundSpeedEstimator& other);
  GroundSpeedEstimator& operator=(const GroundSpeedEstimator& other);
  GroundSpeedEstimator(GroundSpeedEstimator&& other) noexcept;
  GroundSpeedEstimator& operator=(GroundSpeedEstimator&& other) noexcept;
  ~GroundSpeedEstimator();

  /// Live: one more fix, as received. A fix later than the newest is one step of the estimate, and
  /// every result is then that of the constructor given every fix added so far, forgotten ones
  /// included. A fix at the newest fix's time replaces it (a receiver may report an epoch twice,
  /// gpsd's TPV from GGA and then from RMC: the later report is the fuller one), also one step. A
  /// fix older than the newest rebuilds the estimator from the fixes held and it, as the
  /// constructor sorts them (the fused filter then starts again at the oldest held fix). A fix
  /// without a finite time is ignored, as the constructor drops it.
  void add(const core::GpsFix& fix);
  /// Drops the fixes before utc_s (speedAt before the oldest fix left says "no fix before t"). The
  /// estimates of later fixes keep what they taught them, so they do not change as long as utc_s is
  /// at least window_s older than the next fix (the geodesic window reaches back that far).
  void forgetBefore(double utc_s);

  [[nodiscard]] SpeedSample speedAt(double utc_s) const;
  [[nodiscard]] const GroundSpeedParams& params() const { return params_; }
  [[nodiscard]] const std::vector<core::GpsFix>& fixes() const { return fixes_; }
  /// Per-fix estimates (same index as fixes()); NaN where none could be formed.
  [[nodiscard]] const std::vector<double>& speedAtFixes() const { return speed_mps_; }

private:
  /// What the estimate of the next fix needs from the fixes before it (the fused filter's state).
  struct Carry;

  /// Estimates fix i, the one after the last estimated, from *carry_ and appends its results.
  void estimate(std::size_t i);

  std::vector<core::GpsFix> fixes_;
  GroundSpeedParams params_;
  std::vector<double> speed_mps_;
  std::vector<double> course_deg_;
  std::vector<double> accel_mps2_;  // fused: rate of change of the speed, for the interpolation
  std::vector<std::size_t> estimated_;  // indices of fixes with a finite speed, for speedAt's searches
  std::unique_ptr<Carry> carry_;         // after the newest fix
  std::unique_ptr<Carry> before_newest_;  // before it, for add()'s replacement; null until add()
};

}  // namespace monoalt::gps
