// The aircraft's attitude as a function of time, shared by both simulated cameras: roll, pitch and
// yaw as a bias plus sums of sinusoids (gusts are the faster, smaller terms). Pure and seeded.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::sim {

/// One sinusoidal component of an attitude angle.
struct Sinusoid {
  double amplitude_deg = 0.0;
  double period_s = 1.0;
  double phase_rad = 0.0;
};

/// Roll positive = right wing down, pitch positive = nose up, yaw positive = nose to the right
/// (added to the heading). Time is measured from `start_utc_s`.
struct AttitudeProfile {
  double start_utc_s = 0.0;
  double roll_bias_deg = 0.0;
  double pitch_bias_deg = 0.0;
  double yaw_bias_deg = 0.0;
  std::vector<Sinusoid> roll;
  std::vector<Sinusoid> pitch;
  std::vector<Sinusoid> yaw;
  [[nodiscard]] double rollAt(double utc_s) const;
  [[nodiscard]] double pitchAt(double utc_s) const;
  [[nodiscard]] double yawAt(double utc_s) const;
  [[nodiscard]] bool level() const;  ///< all zero: a level flight, as without attitude motion
};

/// A gentle, seeded motion: per axis the main sinusoid with the given amplitude and period plus a
/// gust term of a fifth of the amplitude at about a third of the period, with seeded phases.
AttitudeProfile makeAttitudeProfile(double start_utc_s, double roll_amplitude_deg, double roll_period_s,
                                    double pitch_amplitude_deg, double pitch_period_s, std::uint64_t seed,
                                    double yaw_amplitude_deg = 0.0, double yaw_period_s = 13.0);

/// Body axes in the local east-north-up frame for a heading (degrees true, clockwise from north)
/// and a roll and pitch: yaw, then pitch about the right wing, then roll about the nose.
struct BodyAxes {
  cv::Vec3d forward, right, down;
};
BodyAxes bodyAxes(double heading_deg, double roll_deg, double pitch_deg);

}  // namespace monoalt::sim
