// Scenes for the visual gyro's tests and benchmark: a real landscape photograph taken as the
// distant world and viewed by the forward camera (640x480, f = 500 px) at any attitude through the
// exact pure-rotation homography, optionally with a textured ground plane below at a known height
// (near ground with parallax); then blur, sensor noise and one field. Attitudes and body axes are
// the simulator's (sim::bodyAxes), so the truth follows SPEC section 2 by construction.
// Header-only: shared by tests/unit/gyro and bench/bench_gyro.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/sim/attitude.hpp"

namespace monoalt::test::gyro {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

struct ViewAttitude {
  double roll_deg = 0.0, pitch_deg = 0.0, yaw_deg = 0.0;
};

/// Camera-to-world rotation (east-north-up) of the forward camera, columns = its axes x (right
/// wing), y (belly), z (nose), from the simulator's body axes (yaw = heading).
inline cv::Matx33d cameraToWorld(const ViewAttitude& a) {
  const sim::BodyAxes b = sim::bodyAxes(a.yaw_deg, a.roll_deg, a.pitch_deg);
  return {b.right[0],   b.down[0],  b.forward[0], b.right[1],  b.down[1],
          b.forward[1], b.right[2], b.down[2],    b.forward[2]};
}

/// The truth a gyro should report between two views: the rotation vector of R0^T R1 in camera
/// axes, as (roll about z, pitch about x, yaw about y), degrees.
inline ViewAttitude trueIncrement(const ViewAttitude& a0, const ViewAttitude& a1) {
  const cv::Matx33d q = cameraToWorld(a0).t() * cameraToWorld(a1);
  // Rotation vector: axis from the antisymmetric part, angle from the trace.
  const cv::Vec3d s(q(2, 1) - q(1, 2), q(0, 2) - q(2, 0), q(1, 0) - q(0, 1));
  const double sin_t = 0.5 * cv::norm(s), cos_t = 0.5 * (q(0, 0) + q(1, 1) + q(2, 2) - 1.0);
  const double t = std::atan2(sin_t, cos_t);
  const cv::Vec3d w = sin_t > 1e-15 ? s * (0.5 * t / sin_t) : 0.5 * s;
  return {w[2] / kDeg, w[0] / kDeg, w[1] / kDeg};
}

struct Camera {
  int width = 640, height = 480;
  double focal_px = 500.0;
  int supersample = 2;  ///< rendered at this many times the resolution, then area-averaged
};

/// A photograph taken as the distant world: a pinhole image whose principal point looks level
/// along heading 0, stored at `supersample` times the view's scale.
struct PhotoWorld {
  cv::Mat image;  ///< BGR
  double focal_px = 0.0;
  cv::Point2d centre;
};

/// `centre_y_frac`: the photo row (fraction of its height) seen straight ahead when level. The
/// photo's focal length is the largest that keeps the view inside it at +-max_roll_deg of roll and
/// +-6 degrees of pitch and yaw (beyond, the photo is mirrored at its border).
inline PhotoWorld makePhotoWorld(const cv::Mat& photo, double centre_y_frac, const Camera& cam = {},
                                 double max_roll_deg = 12.0) {
  PhotoWorld w;
  const double cx = 0.5 * photo.cols, cy = centre_y_frac * photo.rows;
  const double half_w = std::min(cx, photo.cols - cx), half_h = std::min(cy, photo.rows - cy);
  const double tx = 0.5 * cam.width / cam.focal_px, ty = 0.5 * cam.height / cam.focal_px;
  const double reach_x = std::tan(std::atan(std::hypot(tx, ty)) + 6.0 * kDeg);
  const double reach_y =
      std::tan(std::atan(ty * std::cos(max_roll_deg * kDeg) + tx * std::sin(max_roll_deg * kDeg)) + 6.0 * kDeg);
  const double photo_focal = std::min(half_w / reach_x, half_h / reach_y);
  const double scale = cam.supersample * cam.focal_px / photo_focal;
  cv::resize(photo, w.image, {}, scale, scale, scale < 1.0 ? cv::INTER_AREA : cv::INTER_CUBIC);
  w.focal_px = cam.supersample * cam.focal_px;
  w.centre = {cx * scale, cy * scale};
  return w;
}

/// Flat ground at `height_m` below the camera, an aerial photograph at `m_per_px`, seen out to
/// `max_range_m` (beyond, the distant photo). The camera is `along_track_m` north of the origin.
struct Ground {
  std::vector<cv::Mat> mips;  ///< BGR float pyramids of the texture (mip 0 = full resolution)
  double m_per_px = 0.2;
  double height_m = 30.0;
  double max_range_m = 400.0;
};

inline Ground makeGround(const cv::Mat& texture, double m_per_px, double height_m, double max_range_m) {
  Ground g;
  g.m_per_px = m_per_px;
  g.height_m = height_m;
  g.max_range_m = max_range_m;
  cv::Mat f;
  texture.convertTo(f, CV_32FC3);
  g.mips.push_back(f);
  while (g.mips.back().cols > 16 && g.mips.size() < 12) {
    cv::Mat next;
    cv::pyrDown(g.mips.back(), next);
    g.mips.push_back(next);
  }
  return g;
}

inline cv::Vec3f bilinear(const cv::Mat& im, double x, double y) {
  x = std::clamp(x, 0.0, im.cols - 1.001);
  y = std::clamp(y, 0.0, im.rows - 1.001);
  const int x0 = static_cast<int>(x), y0 = static_cast<int>(y);
  const float fx = static_cast<float>(x - x0), fy = static_cast<float>(y - y0);
  const cv::Vec3f* r0 = im.ptr<cv::Vec3f>(y0) + x0;
  const cv::Vec3f* r1 = im.ptr<cv::Vec3f>(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

/// The noise-free full frame (8-bit BGR, cam.width x cam.height) at attitude `a`: the distant
/// photo through the pure-rotation homography and, if `ground` is given, the ground plane below.
inline cv::Mat renderView(const PhotoWorld& world, const ViewAttitude& a, const Camera& cam = {},
                          const Ground* ground = nullptr, double along_track_m = 0.0) {
  const int ss = cam.supersample;
  const int w = cam.width * ss, h = cam.height * ss;
  const double f = cam.focal_px * ss, cx = 0.5 * (w - 1), cy = 0.5 * (h - 1);
  const cv::Matx33d ref = cameraToWorld({});
  const cv::Matx33d c = cameraToWorld(a);
  const cv::Matx33d k_view(f, 0, cx, 0, f, cy, 0, 0, 1);
  const cv::Matx33d k_photo(world.focal_px, 0, world.centre.x, 0, world.focal_px, world.centre.y, 0, 0, 1);
  const cv::Matx33d view_to_photo = k_photo * ref.t() * c * k_view.inv();
  cv::Mat big;
  cv::warpPerspective(world.image, big, view_to_photo, {w, h}, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                      cv::BORDER_REFLECT);
  if (ground != nullptr) {
    cv::Mat bigf;
    big.convertTo(bigf, CV_32FC3);
    const double pixel_angle = 1.0 / f;
    for (int y = 0; y < h; ++y) {
      auto* row = bigf.ptr<cv::Vec3f>(y);
      for (int x = 0; x < w; ++x) {
        const cv::Vec3d d = c * cv::Vec3d((x - cx) / f, (y - cy) / f, 1.0);  // world ray (ENU)
        if (d[2] >= 0.0) continue;
        const double t = ground->height_m / -d[2];
        const double range = t * std::sqrt(d.dot(d));
        if (range > ground->max_range_m) continue;
        const double east = t * d[0], north = along_track_m + t * d[1];
        // Footprint of one pixel on the ground, in texture pixels: pick the mip level (trilinear).
        const double sin_graze = -d[2] / std::sqrt(d.dot(d));
        const double footprint = range * pixel_angle / std::max(sin_graze, 1e-3) / ground->m_per_px;
        const double lod =
            std::clamp(std::log2(std::max(footprint, 1.0)), 0.0, static_cast<double>(ground->mips.size() - 1) - 1e-6);
        const int l0 = static_cast<int>(lod);
        const double fl = lod - l0;
        const cv::Mat& base = ground->mips[0];
        const double tx = 0.5 * base.cols + east / ground->m_per_px, ty = 0.5 * base.rows - north / ground->m_per_px;
        auto at = [&](int l) {
          const double s = std::ldexp(1.0, -l);
          return bilinear(ground->mips[static_cast<std::size_t>(l)], tx * s, ty * s);
        };
        cv::Vec3f v = at(l0);
        if (fl > 0.0 && l0 + 1 < static_cast<int>(ground->mips.size()))
          v = static_cast<float>(1.0 - fl) * v + static_cast<float>(fl) * at(l0 + 1);
        row[x] = v;
      }
    }
    bigf.convertTo(big, CV_8UC3);
  }
  cv::Mat out;
  cv::resize(big, out, {cam.width, cam.height}, 0, 0, cv::INTER_AREA);
  return out;
}

/// Blur (Gaussian, sigma in px), seeded Gaussian sensor noise and 8-bit quantisation.
inline cv::Mat degrade(const cv::Mat& frame, double blur_sigma_px, double noise_sigma, std::uint64_t seed) {
  cv::Mat f;
  frame.convertTo(f, CV_32F);
  if (blur_sigma_px > 0.0) cv::GaussianBlur(f, f, {0, 0}, blur_sigma_px);
  if (noise_sigma > 0.0) {
    cv::Mat n(f.size(), f.type());
    cv::RNG rng(seed);
    rng.fill(n, cv::RNG::NORMAL, 0.0, noise_sigma);
    f += n;
  }
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

/// One field of a frame: rows parity, parity + 2, ... (a copy).
inline cv::Mat field(const cv::Mat& frame, int parity) {
  cv::Mat out(frame.rows / 2, frame.cols, frame.type());
  for (int r = 0; r < out.rows; ++r) frame.row(2 * r + parity).copyTo(out.row(r));
  return out;
}

/// A photograph of data/horizon and where its view is centred (sky and far terrain in view).
struct PhotoCase {
  const char* file;
  double centre_y_frac;
  const char* label;
};
inline const std::vector<PhotoCase>& photoCases() {
  static const std::vector<PhotoCase> cases = {
      {"horizon_sea_island_1.jpg", 0.55, "sea island"},
      {"horizon_mountains_meadow_1.jpg", 0.3, "mountains"},
      {"horizon_plain_storm_1.jpg", 0.55, "storm plain"},
      {"horizon_lake_pier_dusk_1.jpg", 0.45, "lake pier"},
      {"horizon_desert_dunes_1.jpg", 0.55, "dunes"},
      {"horizon_aerial_city_tilted_haze_1.jpg", 0.45, "city haze"},
      {"horizon_beach_bridge_cables_1.jpg", 0.6, "bridge cables"},
      {"horizon_sea_dune_grass_1.jpg", 0.4, "dune grass"},
  };
  return cases;
}

/// Seeded uniform numbers for attitudes.
struct Rand {
  std::uint64_t s;
  double uniform(double lo, double hi) {
    s = s * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * static_cast<double>(s >> 11) / 9007199254740992.0;
  }
};

}  // namespace monoalt::test::gyro
