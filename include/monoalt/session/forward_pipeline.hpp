// The forward pipeline for one stream of frames: field extraction and skyline detection, with
// each result stamped at the exposure time of the field it was found in. Used alike by replay
// and the daemon. No I/O.
#pragma once

#include "monoalt/core/frame.hpp"
#include "monoalt/session/settings.hpp"
#include "monoalt/vision/attitude.hpp"
#include "monoalt/vision/skyline.hpp"
#include "monoalt/vision/visual_gyro.hpp"

#include <optional>
#include <vector>

namespace monoalt::session {

/// One row of skyline.csv (SPEC section 8).
struct SkylineSample {
  int frame = -1;
  double utc_s = core::kNaN;        ///< the frame's time (its first field), as in forward.csv
  double field_utc_s = core::kNaN;  ///< exposure time of the field the skyline was found in
  vision::SkylineResult result;
  /// The detector found a line but the previous frames do not confirm it (result.valid is false).
  bool unconfirmed = false;
  /// The detector found a line far from where the tracked horizon, carried on by the gyro, is
  /// (result.valid is false).
  bool off_track = false;
  /// The visual gyro: the rotation since the previous forward field (invalid when it is off).
  vision::GyroResult gyro;
};

/// Why a sample's skyline is not valid, one word: ok, unconfirmed, off_track, or the detector's
/// status (skylineStatusName).
const char* skylineReason(const SkylineSample& s);

/// The aircraft's roll and pitch from a valid skyline (the forward camera looks along the nose:
/// the horizon lies f tan(pitch + mount) below its centre, `mount_pitch_deg` being the camera's
/// nose-up angle on the airframe), for attitude compensation; nullopt if invalid.
std::optional<vision::AttitudeFix> skylineAttitude(const SkylineSample& s, double forward_focal_length_px,
                                                   double mount_pitch_deg = 0.0);

class ForwardPipeline {
public:
  explicit ForwardPipeline(const SessionSettings& settings);

  /// One forward frame (8UC3 BGR, 8UC1 grey or 8UC2 YUYV). A frame of another size than the
  /// forward camera keys say is still measured: the geometry follows the image.
  SkylineSample process(const core::Frame& frame);

  [[nodiscard]] double fieldTime(double frame_utc_s) const;
  [[nodiscard]] const vision::SkylineParams& params() const { return params_; }

private:
  struct Recent {
    double utc_s, roll_deg, offset_px;
  };
  /// The confirmed horizon, carried from field to field by the gyro.
  struct Track {
    bool live = false;
    double roll_deg = 0.0, offset_px = 0.0;
    double roll_tolerance_deg = 0.0, offset_tolerance_px = 0.0;  ///< for the next detection
    int misses = 0;  ///< fields since the last accepted detection
  };
  /// Carries the track to this field; the line the next detection must be near.
  void predictTrack(const vision::GyroResult& gyro);
  /// Acquisition without a track: consecutive plausible detections that move like a horizon.
  bool confirmedByPersistence(const SkylineSample& s, bool plausible);

  vision::FieldParams field_;
  SkylineGate gate_;
  double focal_length_px_;
  Track track_;
  std::vector<Recent> recent_;  ///< the last plausible detections in a row, oldest first
  vision::SkylineParams params_;
  vision::SkylineWorkspace workspace_;
  bool gyro_on_;
  vision::VisualGyro gyro_;
  cv::Mat colour_;  ///< YUYV input converted, reused
};

}  // namespace monoalt::session
