// The forward camera of `monoalt simulate`: a horizon view that rolls and pitches with the
// aircraft, either a real landscape photograph rotated by the attitude or a scene whose horizon
// line is known exactly (real sky above, real ground texture below). Pure and seeded.
#pragma once

#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/sim/attitude.hpp"

namespace monoalt::sim {

enum class HorizonScene {
  photo,  ///< a landscape photograph, rotated and shifted by the attitude: roll truth only
  line    ///< sky above, ground texture below a straight line: roll and offset truth exact
};

struct ForwardCameraParams {
  int width = 640;
  int height = 480;
  double focal_length_px = 500.0;  ///< full-frame pixels: the horizon offset is f * tan(pitch)
  bool interlaced = true;          ///< even rows at the frame time, odd rows one field later
  double blur_sigma_px = 0.7;
  double noise_sigma = 2.0;
  double frame_rate_hz = 30000.0 / 1001.0;
  double start_utc_s = 1780000000.0;  ///< frame 0's first field; the cameras are not synchronised
  double duration_s = 3.0;
  /// photo scene: the photo row (fraction of its height) at the view centre when level.
  double photo_centre_row = 0.5;
  std::uint64_t seed = 1;
};

/// Truth per forward frame (SPEC section 8 forward_truth.csv), at the top field's exposure.
struct ForwardTruthRow {
  int frame = 0;
  double utc_s = core::kNaN;
  double roll_true_deg = core::kNaN;
  double horizon_offset_true_px = core::kNaN;  ///< NaN for photo scenes (the photo's own offset is unknown)
};

class ForwardCameraSimulator {
public:
  /// `photo` (8-bit BGR): the landscape for HorizonScene::photo, or the photograph whose upper part
  /// gives the sky for HorizonScene::line; `ground` (8-bit BGR) is the ground texture for the line
  /// scene (ignored for photo). Throws std::invalid_argument on empty or wrong-typed images.
  ForwardCameraSimulator(HorizonScene scene, const cv::Mat& photo, const cv::Mat& ground, ForwardCameraParams camera,
                         AttitudeProfile attitude);

  [[nodiscard]] int frameCount() const;
  [[nodiscard]] double frameUtc(int k) const;
  /// 8-bit BGR frame k, each field rendered at its own exposure time, blurred and noisy.
  [[nodiscard]] cv::Mat renderFrame(int k) const;
  /// Noise-free view at one instant (whole frame), for tests.
  [[nodiscard]] cv::Mat renderAt(double utc_s) const;
  [[nodiscard]] ForwardTruthRow truth(int k) const;
  [[nodiscard]] const ForwardCameraParams& camera() const { return camera_; }
  [[nodiscard]] HorizonScene scene() const { return scene_; }

private:
  [[nodiscard]] cv::Mat renderView(double utc_s) const;

  HorizonScene scene_;
  ForwardCameraParams camera_;
  AttitudeProfile attitude_;
  cv::Mat photo_;   ///< photo scene: the photo scaled to view pixels; line scene: the sky
  cv::Mat ground_;  ///< line scene: ground texture in view pixels
  cv::Point2d photo_centre_;  ///< view centre in photo_ when level
};

}  // namespace monoalt::sim
