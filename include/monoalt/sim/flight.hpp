// The flight simulator behind `monoalt simulate`: a nadir pinhole camera over textured flat or
// hilly ground, NTSC interlacing, sensor noise, and a noisy 10 Hz NMEA log. Pure and seeded.
#pragma once

#include <array>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/sim/attitude.hpp"

namespace monoalt::sim {

enum class TerrainKind { flat, hills };

struct TerrainParams {
  TerrainKind kind = TerrainKind::flat;
  double amplitude_m = 4.0;     ///< hills: peak height of the sum of components
  double wavelength_m = 80.0;   ///< hills: dominant wavelength
  std::uint64_t seed = 1;
};

/// Ground height above the datum (z up, metres) at local east/north (metres).
class Terrain {
public:
  explicit Terrain(TerrainParams params);
  [[nodiscard]] double heightAt(double east_m, double north_m) const;
  /// Height and its gradient (dh/d east, dh/d north), for Newton's method along camera rays.
  [[nodiscard]] double heightAt(double east_m, double north_m, cv::Point2d& gradient) const;
  [[nodiscard]] const TerrainParams& params() const { return params_; }

private:
  TerrainParams params_;
  struct Wave { double kx, ky, phase, amp; };
  std::vector<Wave> waves_;
};

struct CameraParams {
  int width = 640;
  int height = 480;
  double focal_length_px = 800.0;  ///< full-frame pixels, square pixels
  double cx_px = 319.5;
  double cy_px = 239.5;
  bool interlaced = true;          ///< even rows at the frame time, odd rows one field later
  double blur_sigma_px = 0.7;      ///< optics + sensor MTF, in image pixels
  double noise_sigma = 2.0;        ///< additive Gaussian noise, 8-bit grey levels
  /// Lens distortion (OpenCV's k1, k2, p1, p2, k3) about (cx, cy) with the focal length as fx = fy:
  /// each pixel shows the ground the undistorted ray meets. Zero: the pinhole. Flat terrain only.
  std::array<double, 5> dist{};
};

struct GpsNoiseParams {
  double rate_hz = 10.0;
  double drift_sigma_m = 1.0;       ///< slowly wandering position error (per axis, sum of slow sinusoids)
  double drift_min_period_s = 120.0;///< shortest period of that wander
  double white_sigma_m = 0.02;      ///< per-epoch position jitter
  double speed_sigma_mps = 0.05;    ///< receiver (Doppler) speed-over-ground noise
  double course_sigma_deg = 0.3;
  /// The receiver's speed and course are those of this long before the fix time (a receiver that
  /// filters its Doppler velocity reports it late); the position is always at the fix time.
  double speed_latency_s = 0.0;
  bool write_vtg = true;
};

struct FlightParams {
  double altitude_m = 30.0;         ///< camera height above the datum (flat ground is at 0)
  double speed_mps = 10.0;          ///< mean ground speed
  double speed_wobble_mps = 0.3;    ///< sinusoidal speed variation amplitude
  double speed_wobble_period_s = 7.0;
  /// Ground speed at the end of the flight: from speed_mps at its start (a smooth raised-cosine
  /// ramp, peak acceleration pi/2 x change / duration, constant before and after). NaN: no ramp.
  double speed_end_mps = core::kNaN;
  /// Heading (and so track) change per second, clockwise positive: a flat turn, no bank.
  double turn_rate_deg_s = 0.0;
  double heading_deg = 0.0;         ///< nose direction, true north = 0, clockwise
  double crab_deg = 0.0;            ///< track minus heading: positive = track right of the nose
  double duration_s = 3.0;
  double frame_rate_hz = 30000.0 / 1001.0;
  double start_utc_s = 1780000000.0;///< UTC of frame 0's first field
  double origin_lat_deg = 47.0;
  double origin_lon_deg = 8.0;
  double origin_alt_m = 400.0;      ///< datum height above the ellipsoid, for GGA
  double ground_sample_m = 0.025;   ///< texture metres per texture pixel
  std::uint64_t seed = 1;
  /// Roll, pitch and yaw of the aircraft (and so of the downward camera) over time; yaw adds to
  /// heading_deg. Level by default.
  AttitudeProfile attitude;
};

/// Truth per downward frame (SPEC section 8 truth.csv). NaN for frame 0.
struct TruthRow {
  int frame = 0;
  double utc_s = core::kNaN;
  double altitude_true_m = core::kNaN;    ///< depth along the optical axis of the ground point at the image centre, pair mid-time
  double speed_true_mps = core::kNaN;     ///< at the pair mid-time
  /// Direction and length (frame pixels) of the translation-only image shift of that ground
  /// point between the two frames, seen with the mid-time orientation: what is left of its motion
  /// vector once the rotation is removed. Level flight: 90 - crab, and f * baseline / depth.
  double direction_true_deg = core::kNaN;
  double disparity_true_px = core::kNaN;
  double height_true_m = core::kNaN;      ///< vertical drop from the camera to that ground point
  double roll_true_deg = 0.0, pitch_true_deg = 0.0, yaw_true_deg = 0.0;  ///< at the pair mid-time
  /// Attitude change between the two frames over their time difference.
  double roll_rate_true_deg_s = 0.0, pitch_rate_true_deg_s = 0.0, yaw_rate_true_deg_s = 0.0;
  /// Image motion at the image centre caused by the rotation alone, in the (u, v) convention of
  /// SPEC section 2 (position in the previous frame minus position in the current), frame pixels.
  double rotation_u_px = 0.0, rotation_v_px = 0.0;
};

class FlightSimulator {
public:
  /// texture: 8-bit BGR aerial photograph, north up; throws std::invalid_argument if empty.
  FlightSimulator(const cv::Mat& texture_bgr, TerrainParams terrain, CameraParams camera,
                  FlightParams flight, GpsNoiseParams gps);

  /// Frames whose first field is exposed in [start_utc_s, start_utc_s + duration_s), i.e.
  /// ceil(duration_s * frame_rate_hz): 90 frames for 3 s at 29.97 Hz.
  [[nodiscard]] int frameCount() const;
  [[nodiscard]] double frameUtc(int k) const;  ///< exposure time of frame k's first (top) field
  /// 8-bit BGR frame k: rows of the top field exposed at frameUtc(k), the bottom field one NTSC
  /// field period later (when interlaced), blurred and noisy. Deterministic for (seed, k).
  [[nodiscard]] cv::Mat renderFrame(int k) const;
  /// Noise-free 8-bit BGR image: even rows seen from the aircraft at top_field_utc_s, odd rows at
  /// bottom_field_utc_s (pass the same time twice for a progressive view). renderFrame(k) is this
  /// plus noise; exposed so tests can render any instant.
  [[nodiscard]] cv::Mat renderAt(double top_field_utc_s, double bottom_field_utc_s) const;
  /// Depth along the optical axis (camera height minus ground height) of the ground point seen
  /// at pixel (x, y) at time t: the fixed point D = altitude_m - h(p(t) + D * ray offset).
  [[nodiscard]] double depthAt(double utc_s, cv::Point2d pixel_px) const;
  [[nodiscard]] TruthRow truth(int k) const;
  /// The whole NMEA log (RMC, GGA, VTG per epoch, CRLF line ends) covering the flight plus 1 s
  /// either side.
  [[nodiscard]] std::string nmeaLog() const;
  /// The true (noise-free) fixes at the GPS epochs, for tests of the speed estimators.
  [[nodiscard]] std::vector<core::GpsFix> trueFixes() const;

  /// Aircraft position (local east/north, m) and ground speed at time t (UTC). The flight is
  /// centred on the origin: positionAt(start_utc_s + duration_s / 2) = (0, 0).
  [[nodiscard]] cv::Point2d positionAt(double utc_s) const;
  [[nodiscard]] double speedAt(double utc_s) const;

private:
  // implementation detail left to src/sim/flight.cpp
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace monoalt::sim
