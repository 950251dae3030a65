// Forward camera renderer: inverse mapping from each view pixel to the level scene.
#include "monoalt/sim/forward_camera.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "monoalt/core/time.hpp"
#include "monoalt/core/units.hpp"
#include "splitmix.hpp"

namespace monoalt::sim {

namespace {

constexpr std::uint64_t kForwardSalt = 0x666f72776172645fULL;
// Largest pitch the photo scene leaves room for (the view shifts by f * tan(pitch)).
constexpr double kPhotoPitchMargin_deg = 8.0;

/// Area of the unit pixel square (centred on 0) on the positive side of a line whose normal is
/// (sin_r, cos_r), the line passing at signed distance `d` from the pixel centre: exact box
/// filtering, so that the edge sits where the geometry says to a few thousandths of a pixel.
double pixelAreaBeyond(double d, double sin_r, double cos_r) {
  const double u = std::min(std::abs(sin_r), std::abs(cos_r)), v = std::max(std::abs(sin_r), std::abs(cos_r));
  const double ad = std::abs(d);
  double area;
  if (ad <= 0.5 * (v - u)) {
    area = 0.5 + ad / v;
  } else if (ad < 0.5 * (u + v)) {
    const double t = 0.5 * (u + v) - ad;  // the corner triangle left on the other side
    area = 1.0 - t * t / (2.0 * u * v);
  } else {
    area = 1.0;
  }
  return d >= 0.0 ? area : 1.0 - area;
}

/// The centred square of `src` (of side `side` source pixels) resized to `out_side` pixels.
cv::Mat squareCrop(const cv::Mat& src, cv::Rect band, int out_side) {
  const int side = std::min(band.width, band.height);
  const cv::Rect square(band.x + (band.width - side) / 2, band.y + (band.height - side) / 2, side, side);
  cv::Mat out;
  cv::resize(src(square), out, {out_side, out_side}, 0, 0, side > out_side ? cv::INTER_AREA : cv::INTER_CUBIC);
  return out;
}

}  // namespace

ForwardCameraSimulator::ForwardCameraSimulator(HorizonScene scene, const cv::Mat& photo, const cv::Mat& ground,
                                               ForwardCameraParams camera, AttitudeProfile attitude)
    : scene_(scene), camera_(camera), attitude_(std::move(attitude)) {
  if (photo.empty() || photo.type() != CV_8UC3)
    throw std::invalid_argument("forward camera: the horizon photo must be a non-empty 8-bit BGR image");
  if (camera.width < 16 || camera.height < 16 || !(camera.focal_length_px > 0.0) || !(camera.frame_rate_hz > 0.0))
    throw std::invalid_argument("forward camera: needs width, height >= 16 and focal_length_px, frame_rate_hz > 0");
  // The view reaches this far from its centre at any roll, plus the pitch (or yaw) shift.
  const double reach = std::hypot(0.5 * camera.width, 0.5 * camera.height) +
                       camera.focal_length_px * std::tan(kPhotoPitchMargin_deg * core::kDegToRad) + 4.0;
  if (scene == HorizonScene::photo) {
    const double cx = 0.5 * photo.cols, cy = std::clamp(camera.photo_centre_row, 0.0, 1.0) * photo.rows;
    const double room = std::min({cx, photo.cols - cx, cy, photo.rows - cy});
    const double photo_px_per_view_px = std::max(room, 1.0) / reach;
    cv::resize(photo, photo_, {}, 1.0 / photo_px_per_view_px, 1.0 / photo_px_per_view_px,
               photo_px_per_view_px > 1.0 ? cv::INTER_AREA : cv::INTER_CUBIC);
    photo_centre_ = {cx / photo_px_per_view_px, cy / photo_px_per_view_px};
  } else {
    if (ground.empty() || ground.type() != CV_8UC3)
      throw std::invalid_argument("forward camera: the line scene needs a non-empty 8-bit BGR ground texture");
    const int side = static_cast<int>(std::ceil(2.0 * reach));
    // Sky: the top third of the landscape photograph; ground: the middle of the aerial texture.
    photo_ = squareCrop(photo, {0, 0, photo.cols, std::max(1, photo.rows / 3)}, side);
    ground_ = squareCrop(ground, {0, 0, ground.cols, ground.rows}, side);
    photo_centre_ = {0.5 * side, 0.5 * side};
  }
}

int ForwardCameraSimulator::frameCount() const {
  return static_cast<int>(std::ceil(camera_.duration_s * camera_.frame_rate_hz - 1e-9));
}

double ForwardCameraSimulator::frameUtc(int k) const { return camera_.start_utc_s + k / camera_.frame_rate_hz; }

cv::Mat ForwardCameraSimulator::renderView(double utc_s) const {
  const double roll = attitude_.rollAt(utc_s) * core::kDegToRad;
  const double shift = camera_.focal_length_px * std::tan(attitude_.pitchAt(utc_s) * core::kDegToRad);
  // Yaw turns the distant scene along the horizon: nose right, the scene moves left in the view.
  const double pan = camera_.focal_length_px * std::tan(attitude_.yawAt(utc_s) * core::kDegToRad);
  const double c = std::cos(roll), s = std::sin(roll);
  const double cx = (camera_.width - 1) / 2.0, cy = (camera_.height - 1) / 2.0;
  // View pixel -> level scene: rotate by -roll about the centre, then undo the pitch shift and
  // the yaw pan.
  cv::Mat map(camera_.height, camera_.width, CV_32FC2);
  cv::Mat ground_weight(camera_.height, camera_.width, CV_32FC1);
  for (int y = 0; y < camera_.height; ++y) {
    auto* m = map.ptr<cv::Vec2f>(y);
    auto* w = ground_weight.ptr<float>(y);
    const double dy = y - cy;
    for (int x = 0; x < camera_.width; ++x) {
      const double dx = x - cx;
      const double qx = dx * c - dy * s + pan;
      const double qy = dx * s + dy * c - shift;  // signed distance below the horizon line
      m[x] = cv::Vec2f(static_cast<float>(photo_centre_.x + qx), static_cast<float>(photo_centre_.y + qy));
      w[x] = static_cast<float>(pixelAreaBeyond(qy, s, c));  // pixel area below the line
    }
  }
  cv::Mat view;
  cv::remap(photo_, view, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  if (scene_ == HorizonScene::line) {
    cv::Mat ground_view;
    cv::remap(ground_, ground_view, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    cv::Mat sky_f, ground_f, weight3;
    view.convertTo(sky_f, CV_32FC3);
    ground_view.convertTo(ground_f, CV_32FC3);
    cv::merge(std::vector<cv::Mat>(3, ground_weight), weight3);
    cv::Mat blended = sky_f + weight3.mul(ground_f - sky_f);
    blended.convertTo(view, CV_8UC3);
  }
  if (camera_.blur_sigma_px > 0.0) cv::GaussianBlur(view, view, {0, 0}, camera_.blur_sigma_px);
  return view;
}

cv::Mat ForwardCameraSimulator::renderAt(double utc_s) const { return renderView(utc_s); }

cv::Mat ForwardCameraSimulator::renderFrame(int k) const {
  const double t = frameUtc(k);
  cv::Mat top = renderView(t);
  if (camera_.interlaced) {
    const cv::Mat bottom = renderView(t + core::kNtscFieldPeriod_s);
    for (int y = 1; y < camera_.height; y += 2) bottom.row(y).copyTo(top.row(y));
  }
  if (camera_.noise_sigma > 0.0) {
    cv::RNG rng(splitmix64(camera_.seed ^ kForwardSalt) + static_cast<std::uint64_t>(k));
    cv::Mat noisy(top.size(), CV_32FC3);
    rng.fill(noisy, cv::RNG::NORMAL, 0.0, camera_.noise_sigma);
    cv::Mat f;
    top.convertTo(f, CV_32FC3);
    f += noisy;
    f.convertTo(top, CV_8UC3);
  }
  return top;
}

ForwardTruthRow ForwardCameraSimulator::truth(int k) const {
  ForwardTruthRow r;
  r.frame = k;
  r.utc_s = frameUtc(k);
  r.roll_true_deg = attitude_.rollAt(r.utc_s);
  if (scene_ == HorizonScene::line) {
    r.horizon_offset_true_px = camera_.focal_length_px * std::tan(attitude_.pitchAt(r.utc_s) * core::kDegToRad);
  }
  return r;
}

}  // namespace monoalt::sim
