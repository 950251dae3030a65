// Internal: the skyline detector's shared geometry (lines, grids, the support circle) and constants.
#pragma once

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "monoalt/core/units.hpp"

namespace monoalt::vision::skyline_detail {

using core::kPi;
constexpr double kDegPerRad = core::kRadToDeg;
constexpr int kCellPx = 4;           // fine grid cell, full-frame px
constexpr double kHoughRhoPx = 4.0;  // accumulator offset bin
constexpr int kMaxCandidates = 16;
constexpr double kGapPx = 8.0;        // side statistics leave out this distance either side of a line
constexpr double kFarStripPx = 96.0;  // sky test: the strip of the support circle farthest above

/// Line in full-frame pixels: downward normal n = (sin phi, cos phi), points p with
/// (p - centre) . n = rho. phi > 0 raises the right end (SPEC section 2).
struct Line {
  double phi = 0.0;
  double rho = 0.0;
};

/// Signed distance of p from the line, + = below.
inline double residual(const cv::Point2d& p, const Line& l, const cv::Point2d& c) {
  return (p.x - c.x) * std::sin(l.phi) + (p.y - c.y) * std::cos(l.phi) - l.rho;
}

/// Input pixels, fine (4-px) and coarse (8-px) grid cells and full-frame pixels.
struct Geometry {
  int rs = 1;
  double row_offset = 0.0;
  cv::Point2d centre;
  int fxi = kCellPx, fyi = kCellPx;  // input pixels per fine cell
  int nx = 0, ny = 0;                // fine grid
  double fineX(double i) const { return fxi * i + 0.5 * (fxi - 1); }
  double fineY(double j) const { return rs * (fyi * j + 0.5 * (fyi - 1)) + row_offset; }
  double toFineI(double x) const { return div(x - 0.5 * (fxi - 1), fxi, inv_fxi); }
  double toFineJ(double y) const { return div(div(y - row_offset, rs, inv_rs) - 0.5 * (fyi - 1), fyi, inv_fyi); }
  double toInputY(double y) const { return div(y - row_offset, rs, inv_rs); }
  // Dividing by a power of two is multiplying by its exact reciprocal: the same value, without
  // a division per sample.
  double inv_fxi = 0.0, inv_fyi = 0.0, inv_rs = 0.0;  // 0: not a power of two, divide
  static double reciprocal(int n) { return n > 0 && (n & (n - 1)) == 0 ? 1.0 / n : 0.0; }
  static double div(double v, int n, double inv) { return inv != 0.0 ? v * inv : v / n; }
  void setReciprocals() {
    inv_fxi = reciprocal(fxi);
    inv_fyi = reciprocal(fyi);
    inv_rs = reciprocal(rs);
  }
};

/// Rotation-invariant evidence weight: 1 near the centre, 0 beyond the support radius.
struct Radial {
  double r_full = 0.0, r_zero = 0.0;
  double operator()(double dx, double dy) const {
    const double r = std::sqrt(dx * dx + dy * dy);
    if (r <= r_full) return 1.0;
    if (r >= r_zero) return 0.0;
    return (r_zero - r) / (r_zero - r_full);
  }
  /// Half-length of the chord of the support circle at distance rho from the centre.
  double halfChord(double rho) const { return std::sqrt(std::max(0.0, r_zero * r_zero - rho * rho)); }
};

}  // namespace monoalt::vision::skyline_detail
