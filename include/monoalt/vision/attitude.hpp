// Attitude compensation of the downward motion field (beyond the paper): the aircraft's rotation
// between the two fields of a pair, from the forward camera's skyline for roll and pitch and from
// the vectors themselves for yaw, is removed from every trusted vector before direction and
// disparity. Pure: no I/O, no clocks.
#pragma once

#include <limits>
#include <optional>
#include <utility>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/vision/direction.hpp"
#include "monoalt/vision/motion_field.hpp"

namespace monoalt::vision {

/// Aircraft attitude, degrees (SPEC section 2): roll + = right wing down, pitch + = nose up,
/// yaw + = nose to the right (relative: only its change between two instants is ever used).
struct Attitude {
  double roll_deg = 0.0;
  double pitch_deg = 0.0;
  double yaw_deg = 0.0;
};

/// The downward camera: mounted along the belly with the nose at the image top (SPEC section 2).
struct DownwardCamera {
  double focal_length_px = 800.0;
  cv::Point2d principal_point_px{319.5, 239.5};
};

/// Camera-to-level-world rotation (north-east-down axes, heading 0) of the downward camera.
cv::Matx33d downwardCameraToWorld(const Attitude& a);

/// The pixel at which the camera at attitude `to` sees the world direction that the camera at
/// attitude `from` sees at pixel `p` (a pure rotation: the homography K R_to^T R_from K^-1).
cv::Point2d rotatePixel(const Attitude& from, const Attitude& to, cv::Point2d p, const DownwardCamera& camera);

/// Roll and pitch of the aircraft from the forward camera's skyline: pitch = atan(offset / f).
struct AttitudeFix {
  double utc_s = 0.0;  ///< exposure time of the forward field
  double roll_deg = 0.0;
  double pitch_deg = 0.0;
  /// Relative yaw (the visual gyro's track); NaN where not measured (a skyline cannot see yaw).
  double yaw_deg = std::numeric_limits<double>::quiet_NaN();
};

struct AttitudeSmoothingParams {
  /// Fixes within this of the query time enter a local quadratic fit: the skyline's frame-to-frame
  /// noise is the error floor of the compensation (0.01 deg of pitch is 0.14 px downward).
  double half_window_s = 0.1;
  double max_gap_s = 0.12;  ///< no fix this close on either side of the query time: no attitude
  double keep_s = 2.0;      ///< history kept
  /// Fixes after the pair's middle the fit needs: 2 for a fit centred on the pair, 1 to measure a
  /// pair as soon as the first fix after its second field is in (the fit then leans on the past).
  int min_fixes_after = 2;
  /// A pair whose second field is at most this after the last fix, with none after it (the
  /// forward frame that covers the pair lost its skyline): its rotation is extrapolated along a
  /// line through the fixes before, rather than left as level. 0: never.
  double max_lead_s = 1001.0 / 30000.0;
};

/// The 1-sigma error of the roll and pitch change between two field times that
/// AttitudeHistory::between gives, from its fit's residuals: small where the fixes follow a
/// smooth motion, large where they jump (two lines taken in turn). NaN where the fit passes
/// through its fixes (no residual to judge by).
struct RotationError {
  double roll_deg = std::numeric_limits<double>::quiet_NaN();
  double pitch_deg = std::numeric_limits<double>::quiet_NaN();
};

/// Skyline attitudes over time, queried at the downward fields' exposure times (the cameras are
/// not synchronised). Fixes must arrive in time order.
class AttitudeHistory {
public:
  explicit AttitudeHistory(AttitudeSmoothingParams params = {}) : params_(params) {}
  void add(const AttitudeFix& fix);
  /// Roll and pitch at two field times from ONE local quadratic fit centred between them, so that
  /// their difference is the fitted rate times the interval: the rotation between the fields is
  /// what the compensation needs, and a single fit halves its noise. Needs a fix at or before
  /// t0 and one at or after t1 within max_gap_s, and normally two on each side of the middle
  /// (min_fixes_after after it); across a skyline dropout, what is left (a quadratic through
  /// three fixes, a line through two). Without a fix after t1, a line through those before when
  /// the last is at most max_lead_s before t1; no other extrapolation.
  /// Yaw is fitted the same way where every fix of the fit has one, else it is NaN at both times.
  /// `error` (optional): the rotation's error from the fit (RotationError).
  [[nodiscard]] std::optional<std::pair<Attitude, Attitude>> between(double t0_s, double t1_s,
                                                                     RotationError* error = nullptr) const;
  /// True once fixes later than utc_s + half_window_s have arrived: a pair ending at utc_s is then final.
  [[nodiscard]] bool settled(double utc_s) const;
  /// Fixes within `within_s` of utc_s: how well the skyline is working around then.
  [[nodiscard]] int fixesNear(double utc_s, double within_s) const;
  [[nodiscard]] const AttitudeSmoothingParams& params() const { return params_; }

private:
  AttitudeSmoothingParams params_;
  std::vector<AttitudeFix> fixes_;  ///< in time order, the last keep_s
};

struct CompensationParams {
  bool estimate_yaw = true;   ///< the horizon cannot see yaw: estimate it from the vectors' curl
  double max_yaw_deg = 5.0;   ///< larger yaw estimates between two fields are not believed
  int iterations = 3;
  double tukey_c = 4.685;
  /// The attitudes given carry the yaw too (an autopilot's): their yaw change is removed as it is
  /// and none is estimated from the vectors.
  bool yaw_from_attitude = false;
  /// A second measurement of the yaw change (the visual gyro's, YawPrior) that agrees with the
  /// vectors' within this many combined sigmas is averaged with it, each weighted by its inverse
  /// variance; one that does not is left out (the vectors see the pair itself).
  double yaw_agreement_sigmas = 3.0;
};

/// The yaw change between the two fields measured by another sensor (the forward camera's visual
/// gyro, from the same rigid body), and its 1-sigma error.
struct YawPrior {
  double change_deg = 0.0;
  double sigma_deg = 0.0;
};

struct CompensationResult {
  bool roll_pitch = false;  ///< roll and pitch came from the skyline
  double roll_change_deg = 0.0, pitch_change_deg = 0.0, yaw_change_deg = 0.0;  ///< current - previous
  int vectors = 0;
  /// The vectors' own yaw estimate and its 1-sigma error (NaN when they gave none).
  double vector_yaw_deg = std::numeric_limits<double>::quiet_NaN();
  double vector_yaw_sigma_deg = std::numeric_limits<double>::quiet_NaN();
  /// How a YawPrior was used: not given, averaged in, left out (disagreed), or alone (the vectors
  /// gave no estimate).
  enum class Prior { none, fused, refused, alone } yaw_prior = Prior::none;
};

/// Removes the rotation between the previous and the current field from every trusted vector of
/// `field` and re-runs the direction stage on the result. `previous`/`current` are the skyline
/// attitudes at the two field times, or null when unknown (then only yaw is removed). `yaw_prior`
/// (optional): the gyro's yaw change, fused with the vectors' estimate (CompensationParams).
CompensationResult compensateRotation(MotionField& field, const Attitude* previous, const Attitude* current,
                                      const DownwardCamera& camera, const DirectionParams& direction,
                                      const CompensationParams& params, const YawPrior* yaw_prior = nullptr);

}  // namespace monoalt::vision
