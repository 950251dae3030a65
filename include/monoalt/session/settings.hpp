// The settings of a flight session: both cameras, the pipelines' parameters, the control laws.
// Plain data with defaults in code; runtime::SettingsLoader fills it from YAML (SPEC section 8).
#pragma once

#include <string>
#include <vector>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/control/supervisor.hpp"
#include "monoalt/gps/ground_speed.hpp"
#include "monoalt/vision/attitude.hpp"
#include "monoalt/vision/motion_field.hpp"
#include "monoalt/vision/skyline.hpp"
#include "monoalt/vision/visual_gyro.hpp"

namespace monoalt::session {

struct CameraSettings {
  int width = 640;
  int height = 480;
  bool interlaced = true;
  vision::FieldParity field = vision::FieldParity::top;
  double focal_length_px = 800.0;
  bool principal_point_set = false;
  cv::Point2d principal_point_px{319.5, 239.5};
};

/// A horizon is real only if it persists: a straight road edge or roof line on a view of the
/// ground can look like one for a frame or two, but it moves with the ground, not like a horizon.
struct SkylineGate {
  int confirm_frames = 3;            ///< detections in a row before the skyline counts (1: every one)
  double max_roll_step_deg = 5.0;    ///< per 1/29.97 s between consecutive detections (150 deg/s)
  double max_offset_step_px = 6.0;   ///< per 1/29.97 s (0.7 degree of pitch at f = 500 px)
  double max_abs_roll_deg = 60.0;    ///< beyond the flight envelope (+-45) is not a horizon
  /// Once confirmed, the horizon is tracked: each field the visual gyro carries the last accepted
  /// line on (roll change, pitch change), and a detection farther than these from where the
  /// track puts it is refused (`off_track`); without the gyro the track stands still and the
  /// tolerance grows by max_roll_step_deg / max_offset_step_px a frame.
  double track_roll_tolerance_deg = 1.0;
  double track_offset_tolerance_px = 8.0;
  /// Frames without an accepted detection before the track is dropped and the horizon is
  /// acquired afresh (confirm_frames in a row): 15 = half a second.
  int track_lost_frames = 15;
};

/// Attitude compensation of the downward motion (issues 6 and 13; beyond the paper).
struct AttitudeSettings {
  /// skyline: the forward camera's; mavlink: the autopilot's ATTITUDE (FlightSession::
  /// onAutopilotAttitude), a pair without it measured as with `off`; off: nothing removed.
  enum class Mode { skyline, off, mavlink };
  enum class ControlHeight { vertical, depth };
  /// How long a downward frame waits for the forward camera: `frame` until the forward field
  /// that covers its second field time (one forward frame, ~33 ms); `window` until the skyline
  /// fixes half_window_s after it (0.1 s, the fit centred on the pair).
  enum class Wait { frame, window };
  /// A pair whose rotation the skyline cannot give: `level` measures it with the rotation the
  /// visual gyro gives, else as for a level camera (yaw still removed); `withhold` gives it no
  /// altitude while the skyline worked within the last second or the last rotation measured was
  /// faster than max_rate_without_skyline_deg_s (the rule before issue 13).
  enum class WithoutSkyline { level, withhold };
  /// Where the rotation between two downward fields comes from first: the skyline's fixes, or
  /// the visual gyro's track, the other being the fallback; or both where both have it, weighted
  /// by the errors of their fits (fused).
  enum class RotationSource { skyline, gyro, fused };
  Mode mode = Mode::skyline;  ///< off: the paper's level-camera geometry, nothing removed
  ControlHeight control_height = ControlHeight::vertical;
  Wait wait = Wait::frame;
  WithoutSkyline without_skyline = WithoutSkyline::level;
  RotationSource rotation_source = RotationSource::fused;
  bool gyro = true;  ///< run the visual gyro on every forward field
  /// The visual gyro's yaw change over a downward pair, its 1-sigma error: fused with the vectors'
  /// own estimate (CompensationParams::yaw_agreement_sigmas). 0: the vectors' yaw alone.
  double gyro_yaw_sigma_deg = 0.003;
  vision::AttitudeSmoothingParams smoothing;
  vision::CompensationParams compensation;
  double max_rate_without_skyline_deg_s = 1.0;  ///< WithoutSkyline::withhold only
  /// Nose-up angle of the forward camera on the airframe: the horizon sits f tan(this) below the
  /// image centre in level flight. Calibrate it on the ground (or in level flight).
  double forward_mount_pitch_deg = 0.0;
  /// The skyline's pitch averaged over this long (exponentially) is the level-flight position:
  /// a constant offset is a terrain skyline or the mounting, not pitch, so it never tilts the
  /// geometry. 0: no learning, the level is forward_mount_pitch_deg alone.
  double level_time_s = 60.0;
};

/// The downward lens as `monoalt calibrate` measures it (SPEC section 6). Empty: a pinhole camera.
struct LensSettings {
  std::vector<double> camera_matrix;  ///< [fx, 0, cx, 0, fy, cy, 0, 0, 1], frame pixels; empty: from the camera keys
  std::vector<double> dist_coeffs;    ///< [k1, k2, p1, p2(, k3)]; empty or all zero: no undistortion
};

/// What a FlightSession needs: everything but the devices of the live daemon.
struct SessionSettings {
  CameraSettings down;
  LensSettings down_lens;
  CameraSettings forward{640, 480, true, vision::FieldParity::top, 500.0, false, {319.5, 239.5}};
  vision::MotionParams motion;
  vision::SkylineParams skyline;  ///< row geometry follows `forward` (ForwardPipeline)
  vision::GyroParams gyro;        ///< the forward camera's geometry follows `forward`
  AttitudeSettings attitude;
  SkylineGate skyline_gate;
  altitude::AltitudeParams altitude;
  std::string calibration_table_path;  ///< empty: no calibration table
  gps::GroundSpeedParams speed;
  control::SupervisorParams control;

  /// Copies the camera keys into the pipeline parameter structs (principal point default: the
  /// camera matrix's, else the centre).
  void finalise();
};

}  // namespace monoalt::session
