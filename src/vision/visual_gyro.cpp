// Visual gyro: inverse-compositional rotation-only alignment of two forward fields over a small
// pyramid, robust Gauss-Newton on the strongest-gradient pixel of each cell (see GyroParams).
#include "monoalt/vision/visual_gyro.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "vision/gyro_kernels.hpp"

namespace monoalt::vision {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegToRad = kPi / 180.0;
constexpr double kRadToDeg = 180.0 / kPi;
constexpr int kMaxParams = 5;  // rotation x, y, z (f * rad), gain, offset
static_assert(detail::kGyroBlock == 16, "VisualGyro::Points::padded() pads to 16");

/// exp([w]x): Rodrigues' formula.
cv::Matx33d expRotation(const cv::Vec3d& w) {
  const double theta = cv::norm(w);
  const cv::Matx33d k(0.0, -w[2], w[1], w[2], 0.0, -w[0], -w[1], w[0], 0.0);
  if (theta < 1e-12) return cv::Matx33d::eye() + k;
  const double a = std::sin(theta) / theta, b = (1.0 - std::cos(theta)) / (theta * theta);
  return cv::Matx33d::eye() + a * k + b * (k * k);
}

/// The rotation vector of R (inverse of expRotation), for |angle| < pi.
cv::Vec3d logRotation(const cv::Matx33d& r) {
  const cv::Vec3d s(r(2, 1) - r(1, 2), r(0, 2) - r(2, 0), r(1, 0) - r(0, 1));  // 2 sin(theta) axis
  const double c = std::clamp(0.5 * (r(0, 0) + r(1, 1) + r(2, 2) - 1.0), -1.0, 1.0);
  const double sn = 0.5 * cv::norm(s);
  const double theta = std::atan2(sn, c);
  if (sn < 1e-12) return 0.5 * s;
  return s * (0.5 * theta / sn);
}

/// Camera-to-level-world rotation for a yaw-pitch-roll attitude, forward-camera axes (x right,
/// y down, z forward): R = Ry(yaw) Rx(pitch) Rz(roll), each a right-handed turn (pitch + turns the
/// nose z towards -y, roll + the right wing x towards +y, yaw + the nose towards +x).
cv::Matx33d cameraToLevel(double roll_rad, double pitch_rad, double yaw_rad) {
  const double cr = std::cos(roll_rad), sr = std::sin(roll_rad);
  const double cp = std::cos(pitch_rad), sp = std::sin(pitch_rad);
  const double cy = std::cos(yaw_rad), sy = std::sin(yaw_rad);
  const cv::Matx33d rz(cr, -sr, 0.0, sr, cr, 0.0, 0.0, 0.0, 1.0);
  const cv::Matx33d rx(1.0, 0.0, 0.0, 0.0, cp, -sp, 0.0, sp, cp);
  const cv::Matx33d ry(cy, 0.0, sy, 0.0, 1.0, 0.0, -sy, 0.0, cy);
  return ry * rx * rz;
}

/// The principal point in full-frame pixels (default: the image centre).
cv::Point2d principalPoint(const GyroParams& p, int cols, int rows) {
  return {std::isnan(p.principal_x_px) ? 0.5 * (cols - 1) : p.principal_x_px,
          std::isnan(p.principal_y_px) ? 0.5 * (rows * p.row_scale - 1) : p.principal_y_px};
}

/// Solves the symmetric positive system h x = g (n x n, row-major upper and lower filled) by
/// Cholesky; false if not positive definite.
bool solveCholesky(std::array<double, kMaxParams * kMaxParams> h, int n, std::array<double, kMaxParams> g,
                   std::array<double, kMaxParams>& x) {
  for (int j = 0; j < n; ++j) {
    double d = h[j * n + j];
    for (int k = 0; k < j; ++k) d -= h[j * n + k] * h[j * n + k];
    if (!(d > 0.0)) return false;
    d = std::sqrt(d);
    h[j * n + j] = d;
    for (int i = j + 1; i < n; ++i) {
      double s = h[i * n + j];
      for (int k = 0; k < j; ++k) s -= h[i * n + k] * h[j * n + k];
      h[i * n + j] = s / d;
    }
  }
  for (int i = 0; i < n; ++i) {
    double s = g[i];
    for (int k = 0; k < i; ++k) s -= h[i * n + k] * g[k];
    g[i] = s / h[i * n + i];
  }
  for (int i = n - 1; i >= 0; --i) {
    double s = g[i];
    for (int k = i + 1; k < n; ++k) s -= h[k * n + i] * g[k];
    g[i] = s / h[i * n + i];
  }
  x = g;
  return true;
}

}  // namespace

const char* gyroStatusName(GyroStatus s) {
  switch (s) {
    case GyroStatus::ok:
      return "ok";
    case GyroStatus::bad_input:
      return "bad_input";
    case GyroStatus::no_previous:
      return "no_previous";
    case GyroStatus::dark:
      return "dark";
    case GyroStatus::textureless:
      return "textureless";
    case GyroStatus::degenerate:
      return "degenerate";
    case GyroStatus::diverged:
      return "diverged";
    case GyroStatus::poor_fit:
      return "poor_fit";
  }
  return "unknown";
}

EulerChange eulerChange(double roll_deg, double pitch_deg, const cv::Matx33d& rotation) {
  const cv::Matx33d r = cameraToLevel(roll_deg * kDegToRad, pitch_deg * kDegToRad, 0.0) * rotation;
  // R = Ry Rx Rz: row 1 is (cos p sin r, cos p cos r, -sin p); column 2 is (sin y cos p, ., cos y cos p).
  EulerChange e;
  e.pitch_deg = std::asin(std::clamp(-r(1, 2), -1.0, 1.0)) * kRadToDeg - pitch_deg;
  e.roll_deg = std::atan2(r(1, 0), r(1, 1)) * kRadToDeg - roll_deg;
  e.yaw_deg = std::atan2(r(0, 2), r(2, 2)) * kRadToDeg;
  e.roll_deg = std::remainder(e.roll_deg, 360.0);
  return e;
}

const float* VisualGyro::Level::row(int y) const { return image.ptr<float>(y) + detail::kGyroPad; }
float* VisualGyro::Level::row(int y) { return image.ptr<float>(y) + detail::kGyroPad; }

void VisualGyro::Points::reserve(int capacity) {
  const auto c = static_cast<std::size_t>(capacity + detail::kGyroBlock);
  for (auto* a : {&u, &v, &t, &jx, &jy, &jz, &w})
    if (a->size() < c) a->resize(c);
}

void VisualGyro::Points::pad() {
  // Whole blocks: zero-weight points after the last (the kernels read them, their sums add 0).
  for (auto* a : {&u, &v, &t, &jx, &jy, &jz, &w}) std::fill(a->begin() + n, a->begin() + padded(), 0.0f);
}

VisualGyro::VisualGyro(GyroParams params) : params_(params) {}

void VisualGyro::reset() {
  previous_.present = false;
  have_rate_ = false;
}

namespace {

void allocateLevel(VisualGyro::Level& l, int width, int height) {
  const int cols = detail::kGyroPad + (width + 15) / 16 * 16 + detail::kGyroPad;
  if (l.image.rows != height || l.image.cols != cols || l.image.type() != CV_32FC1) {
    l.image = cv::Mat::zeros(height, cols, CV_32FC1);  // padding stays finite
  }
  l.width = width;
  l.height = height;
}

/// Levels aligned: coarsest_level down to 2, then finest_level (level 1 adds nothing between 2 and 0).
bool aligned(const GyroParams& p, int level) {
  return level == p.finest_level || (level >= 2 && level > p.finest_level && level <= p.coarsest_level);
}

bool paramsUsable(const GyroParams& p) {
  return p.finest_level >= 0 && p.finest_level <= 2 && p.coarsest_level >= p.finest_level && p.coarsest_level <= 6 &&
         (p.row_scale == 1 || p.row_scale == 2) && p.focal_length_px > 0.0 && p.min_gradient > 0.0 &&
         p.max_iterations > 0 && p.tukey_c > 0.0 && p.near_ground_end_px > p.near_ground_start_px;
}

}  // namespace

bool VisualGyro::prepare(const cv::Mat& field, double row_offset_px, Field& out) {
  const GyroParams& p = params_;
  if (field.empty() || field.depth() != CV_8U || (field.channels() != 1 && field.channels() != 3)) return false;
  if (!paramsUsable(p)) return false;
  // The coarsest level needs room for its cells and a border.
  const int halvings_y = p.coarsest_level - (p.row_scale == 2 ? 1 : 0);
  if ((field.cols >> p.coarsest_level) < 16 || (field.rows >> std::max(halvings_y, 0)) < 8) return false;

  const cv::Mat* grey = &field;
  if (field.channels() == 3) {
    cv::cvtColor(field, grey_, cv::COLOR_BGR2GRAY);
    grey = &grey_;
  }
  out.levels.resize(static_cast<std::size_t>(p.coarsest_level) + 1);
  Level& l0 = out.levels[0];
  allocateLevel(l0, field.cols, field.rows);
  l0.sx = 1.0;
  l0.sy = p.row_scale;
  l0.ox = 0.0;
  l0.oy = row_offset_px;
  const int taps = p.row_scale == 2 ? 5 : 3;
  smooth_tmp_.resize(static_cast<std::size_t>(field.cols) + 2 + 64);
  for (int y = 0; y < field.rows; ++y) {
    const std::uint8_t* rows[5];
    for (int k = 0; k < taps; ++k) rows[k] = grey->ptr<std::uint8_t>(std::clamp(y + k - taps / 2, 0, field.rows - 1));
    detail::gyroSmoothRow(rows, taps, field.cols, smooth_tmp_.data(), l0.row(y));
  }
  for (int l = 1; l <= p.coarsest_level; ++l) {
    const Level& a = out.levels[static_cast<std::size_t>(l - 1)];
    Level& b = out.levels[static_cast<std::size_t>(l)];
    b.sx = 2.0 * a.sx;
    b.ox = a.ox + 0.5 * a.sx;
    if (l == 1 && p.row_scale == 2) {  // square cells: halve the width only
      allocateLevel(b, a.width / 2, a.height);
      b.sy = a.sy;
      b.oy = a.oy;
      for (int y = 0; y < b.height; ++y) detail::gyroHalveWidth(a.row(y), b.width, b.row(y));
    } else {
      allocateLevel(b, a.width / 2, a.height / 2);
      b.sy = 2.0 * a.sy;
      b.oy = a.oy + 0.5 * a.sy;
      for (int y = 0; y < b.height; ++y) detail::gyroHalveBoth(a.row(2 * y), a.row(2 * y + 1), b.width, b.row(y));
    }
  }
  const Level& top = out.levels.back();
  double sum = 0.0;
  for (int y = 0; y < top.height; ++y)
    for (int x = 0; x < top.width; ++x) sum += top.row(y)[x];
  out.mean_grey = sum / (static_cast<double>(top.width) * top.height);
  out.cols = field.cols;
  out.rows = field.rows;
  return true;
}

void VisualGyro::selectPoints(Field& f, const GyroHint& hint) {
  const GyroParams& p = params_;
  const cv::Point2d c = principalPoint(p, f.cols, f.rows);
  const double cx = c.x, cy = c.y;
  const double r = std::isfinite(hint.horizon_roll_deg) ? hint.horizon_roll_deg * kDegToRad : 0.0;
  const double offset = std::isfinite(hint.horizon_offset_px) ? hint.horizon_offset_px : 0.0;
  const double sin_r = std::sin(r), cos_r = std::cos(r);
  const auto thr2 = static_cast<float>(p.min_gradient * p.min_gradient);
  f.points.resize(f.levels.size());
  for (int l = 0; l < static_cast<int>(f.levels.size()); ++l) {
    Points& pts = f.points[static_cast<std::size_t>(l)];
    pts.n = 0;
    if (!aligned(p, l)) continue;
    const Level& lev = f.levels[static_cast<std::size_t>(l)];
    // Cells of 4 x cell_height_px at level 0, 16x16 px at levels 2 and 3, 32x32 at level 4.
    const int cw = l <= 2 ? 4 : 2;
    const int ch = std::clamp(static_cast<int>(std::lround((l == 0 ? p.cell_height_px : cw * lev.sx) / lev.sy)), 1, 8);
    const int max_cells = (lev.width / cw + 1) * (lev.height / ch + 1);
    cand_x_.resize(static_cast<std::size_t>(max_cells + 2 * detail::kGyroBlock));
    cand_y_.resize(cand_x_.size());
    const double reach_x = std::max(std::abs(lev.ox - cx), std::abs(lev.sx * (lev.width - 1) + lev.ox - cx));
    int found = 0;
    for (int y0 = 1; y0 + ch <= lev.height - 1; y0 += ch) {
      // A cell row wholly beyond the near-ground cut-off holds no point.
      const double dy_top = lev.sy * y0 + lev.oy - cy;
      if (dy_top * cos_r - reach_x * std::abs(sin_r) - offset >= p.near_ground_end_px) continue;
      const float* rows[8 + 2];
      for (int k = 0; k < ch + 2; ++k) rows[k] = lev.row(y0 - 1 + k);
      found +=
          detail::gyroCellMaxima(rows, ch, cw, lev.width, thr2, y0, cand_x_.data() + found, cand_y_.data() + found);
    }
    const detail::GyroPointGeometry geometry{static_cast<float>(lev.sx),
                                             static_cast<float>(lev.ox - cx),
                                             static_cast<float>(lev.sy),
                                             static_cast<float>(lev.oy - cy),
                                             static_cast<float>(1.0 / lev.sx),
                                             static_cast<float>(1.0 / lev.sy),
                                             static_cast<float>(1.0 / p.focal_length_px),
                                             static_cast<float>(sin_r),
                                             static_cast<float>(cos_r),
                                             static_cast<float>(offset),
                                             static_cast<float>(p.near_ground_start_px),
                                             static_cast<float>(p.near_ground_end_px)};
    pts.reserve(found);
    pts.n = detail::gyroBuildPoints(
        lev.row(0), lev.image.step1(), cand_x_.data(), cand_y_.data(), found, geometry,
        {pts.u.data(), pts.v.data(), pts.t.data(), pts.jx.data(), pts.jy.data(), pts.jz.data(), pts.w.data()});
    pts.pad();
  }
}

namespace {

/// K of a level composed with R^T: template (u, v) -> the level's pixels.
detail::GyroWarp levelWarp(const VisualGyro::Level& lev, const cv::Matx33d& q, double f, double cx, double cy,
                           double gain, double offset) {
  const cv::Matx33d a(f / lev.sx, 0.0, (cx - lev.ox) / lev.sx, 0.0, f / lev.sy, (cy - lev.oy) / lev.sy, 0.0, 0.0, 1.0);
  const cv::Matx33d m = a * q.t();
  detail::GyroWarp w{};
  for (int k = 0; k < 9; ++k) w.m[k] = static_cast<float>(m.val[k]);
  w.xmax = static_cast<float>(lev.width - 1);
  w.ymax = static_cast<float>(lev.height - 1);
  w.gain = static_cast<float>(gain);
  w.offset = static_cast<float>(offset);
  return w;
}

/// Robust sigma (1.4826 MAD) of the residuals of the points inside, from about max_samples of
/// them evenly spread, by a histogram of |r| in eighths of a grey level (a median at 32 or more
/// reads as 32: Tukey's weights then reject nothing anyway).
double robustSigma(const std::vector<float>& residual, const std::vector<float>& inside, int n, int max_samples,
                   std::array<std::uint16_t, 256>& histogram) {
  histogram.fill(0);
  const int stride = std::max(1, n / max_samples);
  int count = 0;
  for (int i = 0; i < n; i += stride) {
    const auto k = static_cast<std::size_t>(i);
    if (inside[k] == 0.0f) continue;
    const float bin = std::min(std::abs(residual[k]) * 8.0f, 255.0f);
    ++histogram[static_cast<std::size_t>(bin)];
    ++count;
  }
  if (count == 0) return 0.0;
  const int half = (count + 1) / 2;
  int below = 0;
  for (int b = 0; b < 256; ++b) {
    const int in_bin = histogram[static_cast<std::size_t>(b)];
    if (below + in_bin >= half) {
      const double within = (half - below - 0.5) / in_bin;  // linear within the bin
      return 1.4826 * (b + within) / 8.0;
    }
    below += in_bin;
  }
  return 1.4826 * 32.0;
}

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations (cv::eigen allocates):
/// values descending, vectors as rows in the same order.
void symmetricEigen(cv::Matx33d a, cv::Matx31d& values, cv::Matx33d& vectors) {
  cv::Matx33d v = cv::Matx33d::eye();
  for (int sweep = 0; sweep < 30; ++sweep) {
    const double off = a(0, 1) * a(0, 1) + a(0, 2) * a(0, 2) + a(1, 2) * a(1, 2);
    const double diag = a(0, 0) * a(0, 0) + a(1, 1) * a(1, 1) + a(2, 2) * a(2, 2);
    if (off <= 1e-30 * diag || off == 0.0) break;
    for (int p = 0; p < 2; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (a(p, q) == 0.0) continue;
        const double theta = 0.5 * (a(q, q) - a(p, p)) / a(p, q);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::abs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0), s = t * c;
        for (int k = 0; k < 3; ++k) {  // a <- J^T a J, v <- v J
          const double akp = a(k, p), akq = a(k, q);
          a(k, p) = c * akp - s * akq;
          a(k, q) = s * akp + c * akq;
        }
        for (int k = 0; k < 3; ++k) {
          const double apk = a(p, k), aqk = a(q, k);
          a(p, k) = c * apk - s * aqk;
          a(q, k) = s * apk + c * aqk;
        }
        for (int k = 0; k < 3; ++k) {
          const double vkp = v(k, p), vkq = v(k, q);
          v(k, p) = c * vkp - s * vkq;
          v(k, q) = s * vkp + c * vkq;
        }
      }
  }
  std::array<int, 3> order{0, 1, 2};
  std::sort(order.begin(), order.end(), [&](int i, int j) { return a(i, i) > a(j, j); });
  for (int r = 0; r < 3; ++r) {
    const int k = order[static_cast<std::size_t>(r)];
    values(r) = a(k, k);
    for (int c = 0; c < 3; ++c) vectors(r, c) = v(c, k);
  }
}

/// The rotation's part of the normal equations with the brightness parameters solved out (the
/// Schur complement: the information on the rotation whatever gain and offset do), its eigen-
/// decomposition, and how many of its directions the view constrains.
struct RotationInformation {
  cv::Matx33d schur;
  cv::Matx31d values;   ///< descending
  cv::Matx33d vectors;  ///< rows, in the order of values
  int strong = 0;       ///< the first `strong` directions hold more than min_ratio of the largest
};

RotationInformation rotationInformation(const std::array<double, kMaxParams * kMaxParams>& h, int n, double min_ratio) {
  RotationInformation info;
  cv::Matx33d a;
  for (int j = 0; j < 3; ++j)
    for (int k = 0; k < 3; ++k) a(j, k) = h[static_cast<std::size_t>(j * n + k)];
  if (n == 5) {
    const double d00 = h[3 * n + 3], d01 = h[3 * n + 4], d11 = h[4 * n + 4];
    const double det = d00 * d11 - d01 * d01;
    if (det > 0.0) {
      const double i00 = d11 / det, i01 = -d01 / det, i11 = d00 / det;
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) {
          const double bj3 = h[static_cast<std::size_t>(j * n + 3)], bj4 = h[static_cast<std::size_t>(j * n + 4)];
          const double bk3 = h[static_cast<std::size_t>(k * n + 3)], bk4 = h[static_cast<std::size_t>(k * n + 4)];
          a(j, k) -= bj3 * (i00 * bk3 + i01 * bk4) + bj4 * (i01 * bk3 + i11 * bk4);
        }
    }
  }
  info.schur = a;
  symmetricEigen(a, info.values, info.vectors);
  for (int k = 0; k < 3; ++k)
    if (info.values(k) > min_ratio * info.values(0) && info.values(k) > 0.0) info.strong = k + 1;
  return info;
}

/// Where the coarse-to-fine Gauss-Newton ended.
struct Alignment {
  cv::Matx33d q = cv::Matx33d::eye();  ///< R_previous^T R_current
  double gain = 1.0, offset = 0.0;
  bool converged = false;
  int iterations = 0;
  RotationInformation info;  ///< of the finest level's last step
  double sigma2 = 0.0;       ///< weighted residual variance of that step
  /// Points inside at that step, whose residuals the scratch buffers still hold (-1: none): the
  /// last step moved the view by less than the tolerance, so they serve the diagnosis as they are.
  int finest_inside = -1;
};

/// Inverse-compositional alignment of the previous field's points onto the current pyramid, from
/// `q0`: coarse levels with Huber weights and no brightness model, the finest with Tukey's and
/// (if enabled) gain and offset. Each step is solved damped, with the directions the view does
/// not constrain held, and composed as R <- exp(-step) R.
Alignment align(const GyroParams& p, const VisualGyro::Field& previous, const VisualGyro::Field& current,
                const cv::Matx33d& q0, VisualGyro::Scratch& scratch) {
  const double f = p.focal_length_px;
  const cv::Point2d c = principalPoint(p, current.cols, current.rows);
  Alignment a;
  a.q = q0;
  double last_step = 0.0;
  for (int l = p.coarsest_level; l >= p.finest_level; --l) {
    if (!aligned(p, l)) continue;
    const VisualGyro::Points& pts = previous.points[static_cast<std::size_t>(l)];
    const VisualGyro::Level& lev = current.levels[static_cast<std::size_t>(l)];
    const int n = pts.n;
    if (n < 8) continue;
    scratch.resize(pts.padded());
    const bool is_finest = l == p.finest_level;
    const double tolerance =
        is_finest ? p.convergence_deg * kDegToRad : p.coarse_convergence_level_px * std::min(lev.sx, lev.sy) / f;
    a.converged = false;
    // Brightness only at the finest level: on a coarse level a smooth sky's ramp reads a shift as
    // an offset, and thin lines across it lead the three together down a wrong valley.
    const int n_params = p.photometric && is_finest ? 5 : 3;
    for (int it = 0; it < p.max_iterations; ++it) {
      ++a.iterations;
      const detail::GyroWarp warp = levelWarp(lev, a.q, f, c.x, c.y, a.gain, a.offset);
      const int inside =
          detail::gyroResiduals(warp, lev.row(0), lev.image.step1(), pts.u.data(), pts.v.data(), pts.t.data(), n,
                                scratch.warped.data(), scratch.residuals.data(), scratch.inside.data());
      if (is_finest) a.finest_inside = inside;
      if (inside < 8) break;
      const double sigma =
          std::max(robustSigma(scratch.residuals, scratch.inside, n, 128, scratch.histogram), p.min_residual_scale);
      detail::GyroNormal ne{};
      detail::gyroAccumulate(scratch.residuals.data(), scratch.inside.data(), pts.w.data(), pts.jx.data(),
                             pts.jy.data(), pts.jz.data(), pts.t.data(), n, static_cast<float>(a.gain),
                             is_finest ? detail::GyroLoss::tukey : detail::GyroLoss::huber,
                             static_cast<float>((is_finest ? p.tukey_c : p.huber_c) * sigma), ne);
      std::array<double, kMaxParams * kMaxParams> h{};
      std::array<double, kMaxParams> g{};
      for (int j = 0, s = 0; j < kMaxParams; ++j)
        for (int k = j; k < kMaxParams; ++k, ++s)
          if (j < n_params && k < n_params) h[j * n_params + k] = h[k * n_params + j] = ne.h[s];
      for (int j = 0; j < n_params; ++j) g[j] = ne.g[j];
      // Damping on the rotation keeps the steps of a weakly constrained axis sane; an axis the
      // view does not constrain at all (yaw over a straight horizon) is held where it is.
      const double trace = h[0] + h[n_params + 1] + h[2 * n_params + 2];
      std::array<double, kMaxParams* kMaxParams> hd = h;
      for (int j = 0; j < 3; ++j) hd[j * n_params + j] += p.damping * trace;
      std::array<double, kMaxParams> delta{};
      if (!solveCholesky(hd, n_params, g, delta)) break;
      a.info = rotationInformation(h, n_params, p.min_information_ratio);
      cv::Vec3d step(delta[0] / f, delta[1] / f, delta[2] / f);
      for (int k = a.info.strong; k < 3; ++k) {
        const cv::Vec3d e(a.info.vectors(k, 0), a.info.vectors(k, 1), a.info.vectors(k, 2));
        step -= step.dot(e) * e;
      }
      a.q = expRotation(-step) * a.q;
      if (n_params == 5) {
        a.gain += delta[3];
        a.offset += delta[4];
      }
      last_step = cv::norm(step);
      a.sigma2 = ne.sum_w > 0.0 ? ne.sum_wr2 / ne.sum_w : 0.0;
      if (!(last_step < p.max_rotation_deg * kDegToRad)) break;
      if (last_step < tolerance) {
        a.converged = true;
        break;
      }
    }
    if (!is_finest) a.converged = true;  // coarse levels only prepare the next
  }
  if (!a.converged && last_step < 4.0 * p.convergence_deg * kDegToRad) a.converged = true;
  return a;
}

/// The fit at the solution, finest level: points in view, inliers, the correlation of the
/// registered intensities, the robust residual sigma and the rotation's covariance.
struct Diagnosis {
  int points_in_view = 0, inliers = 0;
  double correlation = 0.0, residual_sigma = 0.0;
  cv::Vec3d sigma_deg;              ///< pitch, yaw, roll, 1 sigma, all directions
  cv::Vec3d sigma_constrained_deg;  ///< ... only the directions the view constrains
};

Diagnosis diagnose(const GyroParams& p, const VisualGyro::Field& previous, const VisualGyro::Field& current,
                   const Alignment& a, VisualGyro::Scratch& scratch) {
  Diagnosis d;
  const double f = p.focal_length_px;
  const cv::Point2d c = principalPoint(p, current.cols, current.rows);
  const auto finest = static_cast<std::size_t>(p.finest_level);
  const VisualGyro::Points& pts = previous.points[finest];
  const VisualGyro::Level& lev = current.levels[finest];
  const int n = pts.n;
  if (a.finest_inside >= 0) {
    d.points_in_view = a.finest_inside;
  } else {
    scratch.resize(pts.padded());
    const detail::GyroWarp warp = levelWarp(lev, a.q, f, c.x, c.y, a.gain, a.offset);
    d.points_in_view =
        detail::gyroResiduals(warp, lev.row(0), lev.image.step1(), pts.u.data(), pts.v.data(), pts.t.data(), n,
                              scratch.warped.data(), scratch.residuals.data(), scratch.inside.data());
  }
  d.residual_sigma =
      std::max(robustSigma(scratch.residuals, scratch.inside, n, 1024, scratch.histogram), p.min_residual_scale);
  const double cut = p.tukey_c * d.residual_sigma;
  double sw = 0.0, st = 0.0, si = 0.0, stt = 0.0, sii = 0.0, sti = 0.0;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (scratch.inside[k] == 0.0f || !(std::abs(scratch.residuals[k]) < cut)) continue;
    ++d.inliers;
    const double wt = pts.w[k], t = pts.t[k], iw = scratch.warped[k];
    sw += wt;
    st += wt * t;
    si += wt * iw;
    stt += wt * t * t;
    sii += wt * iw * iw;
    sti += wt * t * iw;
  }
  if (sw > 0.0) {
    const double vt = stt / sw - (st / sw) * (st / sw), vi = sii / sw - (si / sw) * (si / sw);
    const double cti = sti / sw - (st / sw) * (si / sw);
    d.correlation = vt > 0.0 && vi > 0.0 ? cti / std::sqrt(vt * vi) : 0.0;
  }
  // Covariance of the rotation, sigma^2 S^-1, from its eigen-directions: all of them, and the
  // constrained ones only (what roll and pitch are worth when yaw is not).
  cv::Matx33d all = cv::Matx33d::zeros(), constrained = cv::Matx33d::zeros();
  const RotationInformation& info = a.info;
  for (int k = 0; k < 3; ++k) {
    const cv::Vec3d e(info.vectors(k, 0), info.vectors(k, 1), info.vectors(k, 2));
    const double lambda = std::max(info.values(k), 1e-12 * std::max(info.values(0), 1e-30));
    all += (e * e.t()) * (1.0 / lambda);
    if (k < info.strong) constrained += (e * e.t()) * (1.0 / lambda);
  }
  for (int axis = 0; axis < 3; ++axis) {
    d.sigma_deg[axis] = std::sqrt(a.sigma2 * all(axis, axis)) / f * kRadToDeg;
    d.sigma_constrained_deg[axis] = std::sqrt(a.sigma2 * constrained(axis, axis)) / f * kRadToDeg;
  }
  return d;
}

}  // namespace

void VisualGyro::Scratch::resize(int n) {
  const auto size = static_cast<std::size_t>(n);
  residuals.resize(size);
  warped.resize(size);
  inside.resize(size);
}

GyroResult VisualGyro::update(const cv::Mat& field, double utc_s, const GyroHint& hint) {
  const GyroParams& p = params_;
  GyroResult res;
  const double row_offset = std::isnan(hint.row_offset_px) ? p.row_offset_px : hint.row_offset_px;
  if (!std::isfinite(utc_s) || !std::isfinite(row_offset) || !prepare(field, row_offset, current_)) {
    res.status = GyroStatus::bad_input;
    return res;
  }
  selectPoints(current_, hint);
  current_.utc_s = utc_s;
  current_.present = true;
  res.mean_grey = current_.mean_grey;
  res.previous_utc_s = previous_.utc_s;
  res.interval_s = utc_s - previous_.utc_s;
  // Whatever happens below, this field is the next one's reference.
  struct Swap {
    VisualGyro& g;
    ~Swap() { std::swap(g.previous_, g.current_); }
  } swap_on_exit{*this};
  auto refuse = [&](GyroStatus s) {
    res.status = s;
    have_rate_ = false;
    return res;
  };

  if (!previous_.present || previous_.cols != current_.cols || previous_.rows != current_.rows ||
      !(res.interval_s > 0.0) || res.interval_s > p.max_interval_s)
    return refuse(GyroStatus::no_previous);
  const auto finest = static_cast<std::size_t>(p.finest_level);
  res.points = previous_.points[finest].n;
  const bool previous_poor = res.points < p.min_points;
  if (previous_poor || current_.points[finest].n < p.min_points) {
    const double grey = previous_poor ? previous_.mean_grey : current_.mean_grey;
    return refuse(grey < p.dark_level ? GyroStatus::dark : GyroStatus::textureless);
  }

  const cv::Matx33d q0 = p.predict && have_rate_ ? expRotation(last_rate_rad_s_ * res.interval_s) : cv::Matx33d::eye();
  const Alignment a = align(p, previous_, current_, q0, scratch_);
  const cv::Vec3d w = logRotation(a.q);
  res.rotation = a.q;
  res.pitch_change_deg = w[0] * kRadToDeg;
  res.yaw_change_deg = w[1] * kRadToDeg;
  res.roll_change_deg = w[2] * kRadToDeg;
  res.gain = a.gain;
  res.offset = a.offset;
  res.iterations = a.iterations;
  if (!a.converged || !(cv::norm(w) * kRadToDeg <= p.max_rotation_deg)) return refuse(GyroStatus::diverged);

  const Diagnosis d = diagnose(p, previous_, current_, a, scratch_);
  res.points_in_view = d.points_in_view;
  res.inliers = d.inliers;
  res.correlation = d.correlation;
  res.residual_sigma = d.residual_sigma;
  res.sigma_pitch_deg = d.sigma_deg[0];
  res.sigma_yaw_deg = d.sigma_deg[1];
  res.sigma_roll_deg = d.sigma_deg[2];
  res.information_ratio = a.info.values(0) > 0.0 ? std::max(a.info.values(2), 0.0) / a.info.values(0) : 0.0;
  const double inlier_fraction = d.points_in_view > 0 ? static_cast<double>(d.inliers) / d.points_in_view : 0.0;
  if (inlier_fraction < p.min_inlier_fraction || d.correlation < p.min_correlation) return refuse(GyroStatus::poor_fit);
  const bool all_constrained = a.info.strong == 3 && d.sigma_deg[0] <= p.max_sigma_deg &&
                               d.sigma_deg[1] <= p.max_sigma_deg && d.sigma_deg[2] <= p.max_sigma_deg;
  if (!all_constrained) {
    // Roll and pitch still count when what the view leaves open is (nearly) a pure yaw.
    const bool open_is_yaw = a.info.strong == 3 || (a.info.strong == 2 && std::abs(a.info.vectors(2, 1)) >= 0.9);
    res.roll_pitch_valid =
        open_is_yaw && d.sigma_constrained_deg[0] <= p.max_sigma_deg && d.sigma_constrained_deg[2] <= p.max_sigma_deg;
    return refuse(GyroStatus::degenerate);
  }
  res.valid = true;
  res.roll_pitch_valid = true;
  res.status = GyroStatus::ok;
  res.confidence = std::clamp(inlier_fraction * d.correlation, 0.0, 1.0);
  last_rate_rad_s_ = w / res.interval_s;
  have_rate_ = true;
  return res;
}

}  // namespace monoalt::vision
