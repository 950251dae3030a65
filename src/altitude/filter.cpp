// Altitude filter (SPEC section 3 step 9): passthrough, 5-sample median, or a gated Kalman filter.
#include "monoalt/altitude/filter.hpp"

#include <algorithm>
#include <cmath>

namespace monoalt::altitude {

namespace {

// The first measurement fixes h to its own sigma, but says nothing about the climb rate: a
// fixed-wing climbs or sinks a few m/s, so 10 m/s (1 sigma) lets the next fixes set it freely.
constexpr double kInitialClimbSigma_mps = 10.0;
// Below 1 m the fractional sigma would become so small that one pixel of disparity noise near
// the ground gates everything out.
constexpr double kMinSigmaAltitude_m = 1.0;
// Keeps S > 0 even for measurement_sigma_frac = 0, so the gate and gain never divide by zero.
constexpr double kMinVariance_m2 = 1e-12;
// So a real step in terrain (a cliff, a roof) cannot lock the filter out forever.
constexpr int kMaxRejectedInRow = 5;

double measurementVariance(double sigma_frac, double altitude_m) {
  const double sigma_m = sigma_frac * std::max(altitude_m, kMinSigmaAltitude_m);
  const double var = sigma_m * sigma_m;
  return std::isfinite(var) ? std::max(var, kMinVariance_m2) : kMinVariance_m2;
}

}  // namespace

AltitudeFilter::AltitudeFilter(FilterParams params) : params_(params) {}

void AltitudeFilter::reset() {
  window_ = {};
  count_ = 0;
  next_ = 0;
  initialised_ = false;
  last_utc_s_ = 0.0;
  last_update_utc_s_ = 0.0;
  h_ = hdot_ = 0.0;
  p00_ = p01_ = p11_ = 0.0;
  rejected_in_row_ = 0;
}

FilterOutput AltitudeFilter::update(double utc_s, double altitude_m) {
  // Infinity is as much "no measurement" as NaN: it would poison every later state.
  const bool have_measurement = std::isfinite(altitude_m);

  switch (params_.kind) {
    case FilterKind::none:
      return {altitude_m, core::kNaN, have_measurement};
    case FilterKind::median5:
      return updateMedian(have_measurement ? altitude_m : core::kNaN);
    case FilterKind::kalman:
      break;
  }
  return updateKalman(utc_s, have_measurement ? altitude_m : core::kNaN);
}

FilterOutput AltitudeFilter::updateMedian(double altitude_m) {
  const bool have_measurement = !std::isnan(altitude_m);
  if (have_measurement) {
    window_[next_] = altitude_m;
    next_ = (next_ + 1) % window_.size();
    count_ = std::min(count_ + 1, window_.size());
  }
  if (count_ == 0) return {core::kNaN, core::kNaN, have_measurement};
  // Insertion sort of at most 5 values: cheaper than std::sort here, and GCC 12 raises a false
  // -Warray-bounds on std::sort over a 5-element std::array.
  std::array<double, 5> sorted = window_;
  for (std::size_t i = 1; i < count_; ++i) {
    const double v = sorted[i];
    std::size_t j = i;
    for (; j > 0 && sorted[j - 1] > v; --j) sorted[j] = sorted[j - 1];
    sorted[j] = v;
  }
  const std::size_t mid = count_ / 2;
  // Even counts (while filling) take the mean of the middle two, so the filter is unbiased then.
  const double median = count_ % 2 == 1 ? sorted[mid] : 0.5 * (sorted[mid - 1] + sorted[mid]);
  return {median, core::kNaN, have_measurement};
}

void AltitudeFilter::initialise(double utc_s, double altitude_m) {
  initialised_ = true;
  last_utc_s_ = utc_s;
  last_update_utc_s_ = utc_s;
  h_ = altitude_m;
  hdot_ = 0.0;
  p00_ = measurementVariance(params_.measurement_sigma_frac, altitude_m);
  p01_ = 0.0;
  p11_ = kInitialClimbSigma_mps * kInitialClimbSigma_mps;
  rejected_in_row_ = 0;
  confirmed_ = false;
}

FilterOutput AltitudeFilter::updateKalman(double utc_s, double altitude_m) {
  const bool have_measurement = !std::isnan(altitude_m);

  // Restart after a gap: the old state says nothing reliable about the terrain below now.
  // A NaN time never triggers it (comparison false); it is handled as dt = 0 below.
  if (initialised_ && utc_s - last_update_utc_s_ > params_.reset_after_s) {
    initialised_ = false;
    rejected_in_row_ = 0;
  }

  if (!initialised_) {
    if (!have_measurement) return {core::kNaN, core::kNaN, false};
    initialise(utc_s, altitude_m);
    return {h_, hdot_, true};
  }

  // Time that does not move forward (repeated, backwards or NaN stamps) is a dt = 0 step: the
  // state is not propagated backwards, and the latest time seen is kept.
  double dt_s = utc_s - last_utc_s_;
  if (!(dt_s > 0.0)) dt_s = 0.0;

  if (!have_measurement) {
    // Report the prediction without committing it, so a run of gaps cannot drift the state.
    return {h_ + hdot_ * dt_s, hdot_, false};
  }

  // Predict: constant velocity, Q from continuous white acceleration of spectral density q.
  const double q = params_.process_accel_mps2 * params_.process_accel_mps2;
  const double dt2 = dt_s * dt_s;
  const double h_pred = h_ + hdot_ * dt_s;
  const double p00 = p00_ + 2.0 * dt_s * p01_ + dt2 * p11_ + q * dt2 * dt_s / 3.0;
  const double p01 = p01_ + dt_s * p11_ + q * dt2 / 2.0;
  const double p11 = p11_ + q * dt_s;

  // Sigma from the predicted altitude, not the measurement: a spike to 10x the height must not
  // widen its own gate by 10x.
  const double r = measurementVariance(params_.measurement_sigma_frac, h_pred);
  const double innovation_m = altitude_m - h_pred;
  const double s = p00 + r;
  const double gate2 = params_.gate_sigma * params_.gate_sigma * s;
  const bool gated_out = !(innovation_m * innovation_m <= gate2);

  // Keep the latest finite time seen; a NaN start time is replaced by the first real one.
  if (std::isfinite(utc_s) && (std::isnan(last_utc_s_) || utc_s > last_utc_s_)) {
    last_utc_s_ = utc_s;
  }

  if (gated_out) {
    // A state no measurement has confirmed yet (one sample since the start or a restart) is no
    // better than the one that disagrees with it: the first pair of a flight measured in a gust
    // without attitude held the filter 40 % off for six frames while the raw altitude was right.
    // The newer one is believed; of three, the two that agree win.
    if (!confirmed_ || rejected_in_row_ >= kMaxRejectedInRow) {
      initialise(last_utc_s_, altitude_m);  // the gate has been wrong for too long: believe it
      return {h_, hdot_, true};
    }
    ++rejected_in_row_;
    h_ = h_pred;
    p00_ = p00;
    p01_ = p01;
    p11_ = p11;
    return {h_, hdot_, false};
  }

  // Update in Joseph form, which keeps P symmetric and positive even with a near-exact
  // measurement (measurement_sigma_frac close to 0).
  const double k0 = p00 / s;
  const double k1 = p01 / s;
  const double a = 1.0 - k0;
  const double c = -k1;
  h_ = h_pred + k0 * innovation_m;
  hdot_ = hdot_ + k1 * innovation_m;
  p00_ = a * a * p00 + k0 * k0 * r;
  p01_ = a * (c * p00 + p01) + k0 * k1 * r;
  p11_ = c * c * p00 + 2.0 * c * p01 + p11 + k1 * k1 * r;
  rejected_in_row_ = 0;
  confirmed_ = true;
  last_update_utc_s_ = last_utc_s_;
  return {h_, hdot_, true};
}

}  // namespace monoalt::altitude
