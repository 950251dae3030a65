// Altitude filter after eq. 3 and calibration: none, a 5-sample median, or a Kalman filter on
// altitude and climb rate. The raw value is always kept by the caller.
#pragma once

#include <array>
#include <cstddef>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::altitude {

enum class FilterKind { none, median5, kalman };

struct FilterParams {
  FilterKind kind = FilterKind::kalman;
  double process_accel_mps2 = 2.0;     ///< kalman: white vertical acceleration (sqrt spectral density)
  double measurement_sigma_frac = 0.01;///< kalman: measurement sigma as a fraction of altitude
  double gate_sigma = 5.0;             ///< kalman: reject innovations beyond this many sigma
  double reset_after_s = 2.0;          ///< kalman: restart if no update for this long
};

struct FilterOutput {
  double altitude_m = core::kNaN;
  double climb_rate_mps = core::kNaN;  ///< NaN for none/median5
  bool accepted = true;                ///< false: the measurement was gated out
};

/// Value type; update() mutates, deterministic.
class AltitudeFilter {
public:
  explicit AltitudeFilter(FilterParams params = {});
  /// Feeds one raw altitude measured at utc_s (NaN = no measurement: returns the prediction or NaN).
  FilterOutput update(double utc_s, double altitude_m);
  void reset();

private:
  FilterOutput updateMedian(double altitude_m);
  FilterOutput updateKalman(double utc_s, double altitude_m);
  void initialise(double utc_s, double altitude_m);

  FilterParams params_;
  // median5
  std::array<double, 5> window_{};
  std::size_t count_ = 0;
  std::size_t next_ = 0;
  // kalman: state [h, hdot], covariance P
  bool initialised_ = false;
  double last_utc_s_ = 0.0;         // time the state [h, hdot] refers to
  double last_update_utc_s_ = 0.0;  // time of the last accepted measurement (for reset_after_s)
  double h_ = 0.0, hdot_ = 0.0;
  double p00_ = 0.0, p01_ = 0.0, p11_ = 0.0;
  int rejected_in_row_ = 0;
  bool confirmed_ = false;  ///< kalman: a measurement agreed with the state since initialise()
};

}  // namespace monoalt::altitude
