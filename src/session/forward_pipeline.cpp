// Forward pipeline: one field of each forward frame, in colour where the camera gives colour.
#include "monoalt/session/forward_pipeline.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "monoalt/vision/field.hpp"

#include <opencv2/imgproc.hpp>

namespace monoalt::session {

const char* skylineReason(const SkylineSample& s) {
  if (s.result.valid) return "ok";
  if (s.unconfirmed) return "unconfirmed";
  if (s.off_track) return "off_track";
  return vision::skylineStatusName(s.result.status);
}

std::optional<vision::AttitudeFix> skylineAttitude(const SkylineSample& s, double forward_focal_length_px,
                                                   double mount_pitch_deg) {
  if (!s.result.valid) return std::nullopt;
  return vision::AttitudeFix{s.field_utc_s, s.result.roll_deg,
                             std::atan(s.result.horizon_offset_px / forward_focal_length_px) * core::kRadToDeg -
                                 mount_pitch_deg};
}

namespace {

vision::GyroParams gyroParams(const SessionSettings& settings, const vision::FieldParams& field) {
  vision::GyroParams g = settings.gyro;
  g.focal_length_px = settings.forward.focal_length_px;
  g.principal_x_px = settings.forward.principal_point_px.x;
  g.principal_y_px = settings.forward.principal_point_px.y;
  g.row_scale = vision::rowScale(field);
  g.row_offset_px = vision::rowOffset(field);
  return g;
}

}  // namespace

ForwardPipeline::ForwardPipeline(const SessionSettings& settings)
    : field_{settings.forward.interlaced, settings.forward.field},
      gate_(settings.skyline_gate),
      focal_length_px_(settings.forward.focal_length_px),
      params_(settings.skyline),
      gyro_on_(settings.attitude.gyro),
      gyro_(gyroParams(settings, field_)) {
  params_.row_scale = vision::rowScale(field_);
  params_.row_offset_px = vision::rowOffset(field_);
}

double ForwardPipeline::fieldTime(double frame_utc_s) const {
  return frame_utc_s + (vision::rowOffset(field_) == 1 ? core::kNtscFieldPeriod_s : 0.0);
}

SkylineSample ForwardPipeline::process(const core::Frame& frame) {
  SkylineSample s;
  s.frame = frame.index;
  s.utc_s = frame.utc_s;
  s.field_utc_s = fieldTime(frame.utc_s);
  const cv::Mat& image = frame.image;
  const bool field = params_.row_scale == 2 && image.rows >= 2;
  const int offset = static_cast<int>(params_.row_offset_px);
  // One field as a strided view (every other row), no copy.
  const cv::Mat view = field ? cv::Mat(image.rows / 2, image.cols, image.type(), const_cast<uchar*>(image.ptr(offset)),
                                       2 * image.step[0])
                             : image;
  // YUYV from a capture card: colour is there, and the sky test needs it (blueness), so the
  // field is converted to BGR rather than reduced to its luma.
  if (image.type() == CV_8UC2) cv::cvtColor(view, colour_, cv::COLOR_YUV2BGR_YUYV);
  const cv::Mat& input = image.type() == CV_8UC2 ? colour_ : view;
  if (gyro_on_) {
    // The horizon the gyro weights the near ground below: the tracked one, else level.
    vision::GyroHint hint;
    if (track_.live) {
      hint.horizon_roll_deg = track_.roll_deg;
      hint.horizon_offset_px = track_.offset_px;
    }
    s.gyro = gyro_.update(input, s.field_utc_s, hint);
  }
  // A live track is carried to this field first: the detector is told where the horizon should
  // be, so that of two parallel lines (the horizon and a rail, a field edge) it keeps the tracked
  // one in a field where the other scores higher.
  std::optional<vision::SkylinePrior> prior;
  if (track_.live) {
    predictTrack(s.gyro);
    prior = vision::SkylinePrior{track_.roll_deg, track_.offset_px, track_.roll_tolerance_deg,
                                 track_.offset_tolerance_px};
  }
  s.result = vision::detectSkyline(input, params_, workspace_, prior ? &*prior : nullptr);
  const vision::SkylineResult& r = s.result;
  const bool plausible = r.valid && std::abs(r.roll_deg) <= gate_.max_abs_roll_deg;
  bool accepted = false;
  if (track_.live) {
    accepted = plausible && prior->admits(r.roll_deg, r.horizon_offset_px);
    s.off_track = plausible && !accepted;
  } else {
    accepted = confirmedByPersistence(s, plausible);
    s.unconfirmed = r.valid && !accepted;
  }
  if (accepted) {
    track_ = Track{true, r.roll_deg, r.horizon_offset_px, 0.0, 0.0, 0};
  } else if (track_.live && ++track_.misses > gate_.track_lost_frames) {
    track_ = Track{};
    recent_.clear();
  }
  s.result.valid = accepted;
  return s;
}

void ForwardPipeline::predictTrack(const vision::GyroResult& gyro) {
  if (gyro.roll_pitch_valid) {
    // The camera turns about its centre: the line turns by the roll change about it, and moves
    // down by the pitch change (the horizon is f tan(pitch) below the centre).
    track_.roll_deg += gyro.roll_change_deg;
    const double pitch_rad = std::atan(track_.offset_px / focal_length_px_) + gyro.pitch_change_deg * core::kDegToRad;
    track_.offset_px = focal_length_px_ * std::tan(pitch_rad);
    track_.roll_tolerance_deg = std::max(track_.roll_tolerance_deg, gate_.track_roll_tolerance_deg);
    track_.offset_tolerance_px = std::max(track_.offset_tolerance_px, gate_.track_offset_tolerance_px);
  } else {
    // No rotation measured: the line may have moved as far as the gate lets a horizon move.
    track_.roll_tolerance_deg = std::max(track_.roll_tolerance_deg, gate_.track_roll_tolerance_deg) +
                                gate_.max_roll_step_deg;
    track_.offset_tolerance_px = std::max(track_.offset_tolerance_px, gate_.track_offset_tolerance_px) +
                                 gate_.max_offset_step_px;
  }
}

bool ForwardPipeline::confirmedByPersistence(const SkylineSample& s, bool plausible) {
  const vision::SkylineResult& r = s.result;
  if (plausible && !recent_.empty()) {
    const Recent& last = recent_.back();
    const double frames = std::max(1.0, (s.field_utc_s - last.utc_s) / core::kNtscFramePeriod_s);
    const bool steady = s.field_utc_s > last.utc_s && frames < 1.5 &&
                        std::abs(r.roll_deg - last.roll_deg) <= gate_.max_roll_step_deg * frames &&
                        std::abs(r.horizon_offset_px - last.offset_px) <= gate_.max_offset_step_px * frames;
    if (!steady) recent_.clear();
  }
  if (!plausible) {
    recent_.clear();
    return false;
  }
  recent_.push_back({s.field_utc_s, r.roll_deg, r.horizon_offset_px});
  if (static_cast<int>(recent_.size()) > gate_.confirm_frames) recent_.erase(recent_.begin());
  return static_cast<int>(recent_.size()) >= gate_.confirm_frames;
}

}  // namespace monoalt::session
