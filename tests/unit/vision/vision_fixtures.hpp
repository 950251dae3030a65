// Shared fixtures for the downward vision tests: frame pairs cut from the real aerial photos
// with a known integer or exact sub-pixel translation, and small statistics helpers.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/vision/block_matcher.hpp"
#include "monoalt/vision/trust.hpp"
#include "support/test_data.hpp"

namespace monoalt::test::vision {

/// A random pair for the matcher-exactness checks. Even trials are full-range noise, odd ones
/// two-level noise (ties between candidates everywhere); trials 0-3 are two independent images,
/// 4 and up a wrapped shift of the current one (a real minimum), 6 and up that shift inverted
/// (every SAD large).
struct RandomPair {
  cv::Mat current, previous;
};
inline RandomPair randomMatchPair(cv::RNG& rng, int trial) {
  const int levels = trial % 2 == 0 ? 256 : 2;
  const cv::Size size(96 + rng.uniform(0, 80), 64 + rng.uniform(0, 50));
  RandomPair p{cv::Mat(size, CV_8UC1), cv::Mat(size, CV_8UC1)};
  rng.fill(p.current, cv::RNG::UNIFORM, 0, levels);
  if (trial < 4) {
    rng.fill(p.previous, cv::RNG::UNIFORM, 0, levels);
  } else {
    cv::Mat shifted;
    cv::copyMakeBorder(p.current, shifted, 0, 5, 0, 3, cv::BORDER_WRAP);
    p.previous = shifted(cv::Rect(3, 5, size.width, size.height)).clone();
    if (trial >= 6) p.previous = cv::Scalar(255) - p.previous;
  }
  return p;
}

/// Block k of a random-pair check: any position, and the two corners for k = 0 and k = 1.
inline cv::Point randomBlockPosition(cv::RNG& rng, cv::Size size, int block_size, int k) {
  cv::Point b(rng.uniform(0, size.width - block_size + 1), rng.uniform(0, size.height - block_size + 1));
  if (k == 0) b = {0, 0};
  if (k == 1) b = {size.width - block_size, size.height - block_size};
  return b;
}

/// The grey version of a cached aerial texture (cached too: the full-size photos are large).
inline const cv::Mat& greyTexture(const std::string& name, double scale) {
  static std::map<std::pair<std::string, double>, cv::Mat> cache;
  const auto key = std::make_pair(name, scale);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  cv::Mat grey;
  cv::cvtColor(aerialTexture(name, scale), grey, cv::COLOR_BGR2GRAY);
  return cache.emplace(key, grey).first->second;
}

/// A pair of grid images with a known motion: a texture point at `p` in `current` is at
/// `p + (dx, dy)` in `previous` (SPEC section 2: best position in previous minus position in
/// current).
struct ShiftedPair {
  cv::Mat previous;
  cv::Mat current;
  double dx = 0.0;
  double dy = 0.0;
};

/// Integer motion from two crops of the same image. With current(p) = T(p + c) and
/// previous(p) = T(p + q), the point T(s) sits at s - c in current and s - q in previous, so
/// (dx, dy) = c - q: the previous crop starts at (x0 - dx, y0 - dy).
inline ShiftedPair integerPair(const cv::Mat& grey, int x0, int y0, int w, int h, int dx, int dy) {
  ShiftedPair p;
  p.current = grey(cv::Rect(x0, y0, w, h)).clone();
  p.previous = grey(cv::Rect(x0 - dx, y0 - dy, w, h)).clone();
  p.dx = dx;
  p.dy = dy;
  return p;
}

/// Exact sub-pixel motion: a full-resolution photo is blurred (Gaussian, `sigma_px` output
/// pixels, so the result is band-limited) and area-averaged by an integer `factor`. Both
/// images sample the same continuous image, box-filtered over factor x factor source pixels,
/// at positions that differ by (a, b) source pixels, i.e. exactly (a, b) / factor output
/// pixels: current(p) = C(f p + X), previous(p) = C(f p + X + a) gives dx = -a / f.
class SubpixelSource {
public:
  /// `region` is the area of the full-size grey photo kept (blurred once) for the crops.
  SubpixelSource(const std::string& name, cv::Rect region, int factor, double sigma_px) : factor_(factor) {
    const cv::Mat& full = greyTexture(name, 1.0);
    region &= cv::Rect(0, 0, full.cols, full.rows);
    if (sigma_px > 0.0) {
      cv::GaussianBlur(full(region), blurred_, cv::Size(), sigma_px * factor, sigma_px * factor, cv::BORDER_REFLECT);
    } else {
      blurred_ = full(region).clone();
    }
  }

  /// An output image of size (w, h) whose top-left output pixel covers source pixels from
  /// (sx, sy) of the region.
  [[nodiscard]] cv::Mat image(int sx, int sy, int w, int h) const {
    cv::Mat out;
    cv::resize(blurred_(cv::Rect(sx, sy, w * factor_, h * factor_)), out, cv::Size(w, h), 0, 0, cv::INTER_AREA);
    return out;
  }

  /// current from source offset (sx, sy); previous moved so that the truth is
  /// (dx, dy) = (-a, -b) / factor with (a, b) the source offset of previous from current.
  [[nodiscard]] ShiftedPair pair(int sx, int sy, int w, int h, int a, int b) const {
    ShiftedPair p;
    p.current = image(sx, sy, w, h);
    p.previous = image(sx + a, sy + b, w, h);
    p.dx = -double(a) / factor_;
    p.dy = -double(b) / factor_;
    return p;
  }

  [[nodiscard]] int factor() const { return factor_; }
  [[nodiscard]] cv::Size size() const { return blurred_.size(); }

private:
  int factor_;
  cv::Mat blurred_;
};

/// Adds zero-mean Gaussian noise of `sigma` grey levels (seeded), saturating to 8 bits.
inline cv::Mat withNoise(const cv::Mat& grey, double sigma, std::uint64_t seed) {
  cv::Mat noise(grey.size(), CV_32F);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::NORMAL, 0.0, sigma);
  cv::Mat f;
  grey.convertTo(f, CV_32F);
  f += noise;
  cv::Mat out;
  f.convertTo(out, CV_8U);
  return out;
}

inline double median(std::vector<double> v) {
  if (v.empty()) return std::nan("");
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

/// The median SadCone floor of a frame's feature-block matches: the frame scale judgeMatch's
/// adaptive rule takes (the same median, the upper one of an even count, as MotionAnalyser).
inline double frameFloor(const std::vector<monoalt::vision::MatchResult>& matches) {
  std::vector<double> floors;
  for (const auto& m : matches) {
    if (m.valid) floors.push_back(monoalt::vision::sadCone(m).floor);
  }
  return floors.empty() ? 0.0 : median(floors);
}

inline double quantileOf(std::vector<double> v, double q) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::lround(q * double(v.size() - 1)));
  return v[i];
}

inline double wrapDeg180(double a) {
  a = std::fmod(a, 360.0);
  if (a > 180.0) a -= 360.0;
  if (a <= -180.0) a += 360.0;
  return a;
}

}  // namespace monoalt::test::vision

namespace monoalt::vision {
/// Lets GoogleTest print a status by name.
inline void PrintTo(BlockStatus s, std::ostream* os) { *os << blockStatusName(s); }
}  // namespace monoalt::vision
