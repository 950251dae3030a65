// Visual gyro (SPEC section 4, issue 13): the aircraft's rotation between two consecutive forward
// fields, from registering the distant part of the view (sky structure, skyline, far terrain)
// under the pure-rotation homography K R K^-1. Pure: no I/O, clocks, threads or logging.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::vision {

/// Tuning of VisualGyro. Lengths are in full-frame pixels unless a name says `level`, grey levels
/// are 8-bit, angles are degrees.
///
/// Design: a direct (photometric) rotation-only alignment, inverse compositional.
/// 1. Each field becomes a pyramid of float images: level 0 is the input smoothed, level 1 the
///    field at half width (square 2x2-px cells), then halvings of both sides down to 40x30.
/// 2. On each field, for the next pair: the pixel of strongest gradient in each cell of levels
///    0, 2, 3 and 4, kept with its intensity, its near-ground weight and the Jacobian of its
///    intensity with respect to a small rotation (from its gradient and the pinhole model).
/// 3. Coarse to fine (4, 3, 2, 0), Gauss-Newton finds the rotation R that carries the previous
///    field's points onto the current field through K R^T K^-1: Huber weights on the coarse
///    levels, Tukey's at level 0 (scale from the residuals' MAD), a brightness gain and offset at
///    level 0 only, damped steps, directions the view does not constrain held fixed.
/// 4. Valid only with enough texture on both fields, a converged fit within max_rotation_deg,
///    most points inliers, the registered intensities correlated with the previous field's, and
///    every axis constrained (a straight horizon alone cannot see yaw: then `degenerate`, with
///    roll and pitch still given).
/// Near ground at the bottom of the view moves with the aircraft's translation (parallax): its
/// weight falls to zero below the horizon line given by the hint (default: the principal point's
/// row), and what parallax is left is a Tukey outlier.
struct GyroParams {
  // Geometry of the forward camera (SPEC section 2): pinhole, full-frame pixels.
  double focal_length_px = 500.0;
  /// Principal point; NaN = the image centre ((width - 1) / 2, (rows * row_scale - 1) / 2).
  double principal_x_px = std::numeric_limits<double>::quiet_NaN();
  double principal_y_px = std::numeric_limits<double>::quiet_NaN();
  /// Full-frame pixel rows per input row: 2 for one field of an interlaced frame, 1 for a frame.
  int row_scale = 1;
  /// Full-frame row of input row 0 (1 for the bottom field); GyroHint can override it per field.
  double row_offset_px = 0.0;

  // Pyramid: level 0 is the input smoothed by [1 2 1] across and [1 4 6 4 1] down on a field
  // ([1 2 1] on a frame): a field samples every other row of the sensor, and the detail it aliases
  // moves against the scene; unsmoothed, horizontal edges put pitch and roll off by up to 0.05
  // degree. Level 1 halves the width only when row_scale is 2 (square 2x2-px cells), else both
  // sides; every further level halves both. Aligned: coarsest_level down to level 2, then
  // finest_level (level 1 adds nothing between 2 and 0).
  int finest_level = 0;    ///< the alignment ends here (0 = the input's own pixels; 0, 1 or 2)
  int coarsest_level = 4;  ///< ... and starts here (40x30 cells of 16x16 px on a 640x240 field)

  // Points (on the previous field): the pixel of strongest gradient in each cell, cells of 4 px by
  // cell_height_px at level 0, 16x16 px at levels 2 and 3, 32x32 at level 4.
  double cell_height_px = 8.0;  ///< rounded to whole input rows, 1 to 8 of them
  double min_gradient = 2.0;    ///< weakest central-difference gradient kept, grey levels per level pixel

  // Near ground (parallax): the weight is 1 up to near_ground_start_px below the hint's horizon
  // line, falls linearly to 0 at near_ground_end_px. At 30 m and 20 m/s (0.67 m a frame) ground
  // 60 px below the horizon moves 0.16 px a frame with the translation (0.02 degree of pitch),
  // 100 px below 0.45 px; Tukey's weights reject most of what is left.
  double near_ground_start_px = 0.0;
  double near_ground_end_px = 60.0;

  // Solve.
  int max_iterations = 10;                    ///< Gauss-Newton steps per level, at most
  double convergence_deg = 0.001;             ///< the finest level ends when a step turns the view by less than this
  double coarse_convergence_level_px = 0.05;  ///< ... a coarser one when it moves its pixels by less than this
  double tukey_c = 4.685;  ///< Tukey's constant at the finest level, in robust sigmas of the residual
  /// Huber's constant on the coarser levels: there a point still off by pixels (an edge seen only
  /// by a few points: yaw over a level horizon) must keep pulling, not be rejected.
  double huber_c = 1.345;
  /// Added to the rotation's normal equations, times their trace: an axis the view does not
  /// constrain (yaw over a straight horizon) stays put instead of wandering with the noise, and
  /// a weakly constrained one still converges (the damping moves no solution, only the steps).
  double damping = 0.01;
  /// A direction of rotation whose information is under this fraction of the best constrained
  /// one's is not constrained by the view (a straight horizon: 0.0005; the landscapes: 0.012 and up).
  double min_information_ratio = 0.003;
  double min_residual_scale = 1.5;  ///< floor of the robust sigma, grey levels (noise-free scenes)
  bool photometric = true;          ///< estimate a brightness gain and offset (auto exposure)
  bool predict = true;              ///< start from the previous rate times the interval

  // Validity.
  int min_points = 150;              ///< fewer points at the finest level: textureless (or dark)
  double dark_level = 20.0;          ///< mean grey below this and textureless: dark (night, lens covered)
  double min_inlier_fraction = 0.5;  ///< of the points inside the current field
  double min_correlation = 0.7;      ///< registered intensities vs the previous field's (weighted NCC)
  double max_sigma_deg = 0.02;       ///< an axis less well determined than this (1 sigma): degenerate
  double max_rotation_deg = 6.0;     ///< a larger rotation between two fields is not believed
  double max_interval_s = 0.1;       ///< the previous field older than this: no_previous
};

enum class GyroStatus {
  ok,
  bad_input,    ///< empty, not 8-bit grey/BGR, too small for the pyramid, or bad parameters
  no_previous,  ///< first field, a new geometry, time not increasing or the previous field too old
  dark,         ///< too little texture and dark: night, lens covered
  textureless,  ///< too little texture: blank sky, fog, uniform grey, covered by something bright
  degenerate,   ///< registered, but an axis is not constrained (a straight horizon cannot see yaw)
  diverged,     ///< the fit did not converge, left the view, or turned more than max_rotation_deg
  poor_fit      ///< converged, but too few inliers or the registered intensities do not correlate
};
const char* gyroStatusName(GyroStatus s);

/// Per-field hint: where the horizon probably is (from a verified skyline, or the attitude kept
/// by integrating the gyro; default: level flight). It places the near-ground weight of this
/// field's points, which serve when the next field is measured against this one. Non-finite
/// values count as 0.
struct GyroHint {
  double horizon_roll_deg = 0.0;   ///< the line's roll (positive: its right end higher)
  double horizon_offset_px = 0.0;  ///< signed distance below the principal point (SkylineResult's convention)
  /// Full-frame row of input row 0 for this field; NaN = GyroParams::row_offset_px.
  double row_offset_px = std::numeric_limits<double>::quiet_NaN();
};

/// The rotation from the previous field to this one, in the forward camera's axes (x right wing,
/// y belly, z nose): the rotation vector's components about the nose (roll, + = right wing down),
/// the right wing (pitch, + = nose up) and the belly (yaw, + = nose right). These are body-axis
/// increments: they equal the Euler-angle changes only for a level aircraft (see eulerChange).
struct GyroResult {
  bool valid = false;
  GyroStatus status = GyroStatus::bad_input;
  bool roll_pitch_valid = false;  ///< valid, or degenerate in yaw only: roll and pitch are measured
  double roll_change_deg = 0.0, pitch_change_deg = 0.0, yaw_change_deg = 0.0;
  /// R_previous^T R_current, camera axes: a direction d seen in the previous field is seen along
  /// rotation^T d in this one.
  cv::Matx33d rotation = cv::Matx33d::eye();
  double interval_s = 0.0;  ///< since the previous field
  double previous_utc_s = 0.0;
  // Diagnostics.
  double sigma_roll_deg = 0.0, sigma_pitch_deg = 0.0, sigma_yaw_deg = 0.0;  ///< 1 sigma, from the fit
  /// Least over most information on the rotation (eigenvalues): under min_information_ratio, a
  /// direction is not constrained.
  double information_ratio = 0.0;
  double residual_sigma = 0.0;      ///< robust sigma of the photometric residual, grey levels
  double correlation = 0.0;         ///< weighted NCC of the registered intensities, inliers
  double gain = 1.0, offset = 0.0;  ///< brightness change: current ~ gain * previous + offset
  int points = 0;                   ///< points of the previous field at the finest level
  int points_in_view = 0;           ///< ... that fell inside the current field
  int inliers = 0;                  ///< ... within Tukey's scale
  int iterations = 0;               ///< Gauss-Newton steps, all levels
  double confidence = 0.0;          ///< 0..1: inlier fraction x correlation, 0 when not valid
  double mean_grey = 0.0;           ///< of the current field
};

/// Euler-angle changes (yaw-pitch-roll, SPEC section 2) of an aircraft at `roll_deg`, `pitch_deg`
/// that turns by `rotation` (GyroResult::rotation, body axes): what the attitude history needs.
struct EulerChange {
  double roll_deg = 0.0, pitch_deg = 0.0, yaw_deg = 0.0;
};
EulerChange eulerChange(double roll_deg, double pitch_deg, const cv::Matx33d& rotation);

/// The gyro over a stream of fields: keeps the previous field's pyramid and points, and reuses
/// every buffer, so a steady stream allocates nothing.
class VisualGyro {
 public:
  explicit VisualGyro(GyroParams params = {});

  /// One forward field (8-bit grey or BGR, any row stride: a strided view of every other row is
  /// fine) exposed at `utc_s`. Measures the rotation since the previous field given, then keeps
  /// this one as the next reference (unless it is bad input).
  GyroResult update(const cv::Mat& field, double utc_s, const GyroHint& hint = {});
  /// Forgets the previous field (e.g. after a gap in the stream).
  void reset();
  [[nodiscard]] const GyroParams& params() const { return params_; }

  // Internals, public for the implementation's helpers.
  /// One pyramid level: a float image (each row padded either side) and where its pixel
  /// centres lie in the full frame (X = sx * x + ox, Y = sy * y + oy).
  struct Level {
    cv::Mat image;  ///< CV_32FC1, the pixels from column detail::kGyroPad on
    int width = 0, height = 0;
    double sx = 1.0, sy = 1.0, ox = 0.0, oy = 0.0;
    [[nodiscard]] const float* row(int y) const;
    [[nodiscard]] float* row(int y);
  };
  /// The points of one level, structure of arrays padded to whole blocks with zero-weight points:
  /// normalised position (u, v) = ((X - cx) / f, (Y - cy) / f), intensity, the Jacobian of the
  /// intensity with respect to a small rotation about x, y, z in units of f * rad (grey levels per
  /// pixel), and the near-ground weight.
  struct Points {
    std::vector<float> u, v, t, jx, jy, jz, w;  ///< at least padded() long
    int n = 0;
    void reserve(int capacity);
    void pad();
    [[nodiscard]] int padded() const { return (n + 15) / 16 * 16; }
  };
  /// Per-iteration buffers (at least the points' padded count).
  struct Scratch {
    std::vector<float> residuals, warped, inside;
    std::array<std::uint16_t, 256> histogram{};
    void resize(int n);
  };
  struct Field {
    std::vector<Level> levels;
    std::vector<Points> points;  ///< per level (empty below finest_level)
    double utc_s = 0.0;
    double mean_grey = 0.0;
    bool present = false;
    int cols = 0, rows = 0;
  };

 private:
  [[nodiscard]] bool prepare(const cv::Mat& field, double row_offset_px, Field& out);
  void selectPoints(Field& f, const GyroHint& hint);

  GyroParams params_;
  Field previous_, current_;
  cv::Mat grey_;
  // The last valid rotation rate, for the prediction.
  cv::Vec3d last_rate_rad_s_{0.0, 0.0, 0.0};
  bool have_rate_ = false;
  // Buffers reused per field and per iteration.
  std::vector<std::uint16_t> smooth_tmp_;
  std::vector<std::int32_t> cand_x_, cand_y_;
  Scratch scratch_;
};

}  // namespace monoalt::vision
