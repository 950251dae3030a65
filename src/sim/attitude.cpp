// Attitude profiles and body axes for the simulated cameras.
#include "monoalt/sim/attitude.hpp"

#include <cmath>

#include "splitmix.hpp"

#include "monoalt/core/units.hpp"

namespace monoalt::sim {

namespace {

constexpr std::uint64_t kAttitudeSalt = 0x666f72776172645fULL;

double sumAt(double t, const std::vector<Sinusoid>& parts) {
  double v = 0.0;
  for (const Sinusoid& s : parts) v += s.amplitude_deg * std::sin(2.0 * core::kPi * t / s.period_s + s.phase_rad);
  return v;
}

double phase(std::uint64_t h, int slot) {
  return 2.0 * core::kPi * static_cast<double>((h >> (16 * slot)) & 0xffff) / 65536.0;
}

std::vector<Sinusoid> axis(double amplitude_deg, double period_s, double main_phase, double gust_period_ratio,
                           double gust_phase) {
  if (amplitude_deg == 0.0) return {};
  return {{amplitude_deg, period_s, main_phase}, {0.2 * amplitude_deg, gust_period_ratio * period_s, gust_phase}};
}

}  // namespace

double AttitudeProfile::rollAt(double utc_s) const { return roll_bias_deg + sumAt(utc_s - start_utc_s, roll); }
double AttitudeProfile::pitchAt(double utc_s) const { return pitch_bias_deg + sumAt(utc_s - start_utc_s, pitch); }
double AttitudeProfile::yawAt(double utc_s) const { return yaw_bias_deg + sumAt(utc_s - start_utc_s, yaw); }

bool AttitudeProfile::level() const {
  return roll_bias_deg == 0.0 && pitch_bias_deg == 0.0 && yaw_bias_deg == 0.0 && roll.empty() && pitch.empty() &&
         yaw.empty();
}

AttitudeProfile makeAttitudeProfile(double start_utc_s, double roll_amplitude_deg, double roll_period_s,
                                    double pitch_amplitude_deg, double pitch_period_s, std::uint64_t seed,
                                    double yaw_amplitude_deg, double yaw_period_s) {
  AttitudeProfile a;
  a.start_utc_s = start_utc_s;
  const std::uint64_t h = splitmix64(seed ^ kAttitudeSalt);
  a.roll = axis(roll_amplitude_deg, roll_period_s, 0.0, 0.31, phase(h, 0));
  a.pitch = axis(pitch_amplitude_deg, pitch_period_s, 0.5 * core::kPi, 0.37, phase(h, 1));
  a.yaw = axis(yaw_amplitude_deg, yaw_period_s, phase(h, 2), 0.29, phase(h, 3));
  return a;
}

BodyAxes bodyAxes(double heading_deg, double roll_deg, double pitch_deg) {
  const double psi = heading_deg * core::kDegToRad, th = pitch_deg * core::kDegToRad, ph = roll_deg * core::kDegToRad;
  const cv::Vec3d up(0.0, 0.0, 1.0);
  const cv::Vec3d f0(std::sin(psi), std::cos(psi), 0.0), r0(std::cos(psi), -std::sin(psi), 0.0), d0 = -up;
  // Nose up: the nose rises towards up and the belly turns forward.
  const cv::Vec3d f1 = std::cos(th) * f0 + std::sin(th) * up;
  const cv::Vec3d d1 = std::cos(th) * d0 + std::sin(th) * f0;
  // Right wing down: the right wing turns towards the belly, the belly towards the left.
  BodyAxes b;
  b.forward = f1;
  b.right = std::cos(ph) * r0 + std::sin(ph) * d1;
  b.down = std::cos(ph) * d1 - std::sin(ph) * r0;
  return b;
}

}  // namespace monoalt::sim
