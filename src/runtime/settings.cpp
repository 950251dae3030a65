// YAML settings: layering, validation of type and range per key, warnings for unknown keys.
#include "monoalt/runtime/settings.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "monoalt/runtime/text_file.hpp"

namespace monoalt::runtime {
namespace {

using Apply = std::function<void(const YAML::Node&, Settings&)>;

struct KeySpec {
  std::string key;
  std::string doc;  // "type, range, default: meaning"
  Apply apply;
};

// Thrown by the converters; the loader adds source and key.
struct BadValue {
  std::string what;
};

// The YAML text of a value, quoted where needed, so that parsing it again gives the same node.
std::string scalarText(const YAML::Node& n) {
  YAML::Emitter e;
  e << YAML::Flow << n;
  return e.c_str();
}

double toDouble(const YAML::Node& n, double lo, double hi) {
  double v = 0.0;
  if (!n.IsScalar() || !YAML::convert<double>::decode(n, v) || !std::isfinite(v)) {
    throw BadValue{"expected a number"};
  }
  if (v < lo || v > hi) {
    std::ostringstream os;
    os << "must be in [" << lo << ", " << hi << "]";
    throw BadValue{os.str()};
  }
  return v;
}

int toInt(const YAML::Node& n, int lo, int hi) {
  long long v = 0;
  if (!n.IsScalar() || !YAML::convert<long long>::decode(n, v)) throw BadValue{"expected an integer"};
  if (v < lo || v > hi) {
    throw BadValue{"must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]"};
  }
  return static_cast<int>(v);
}

bool toBool(const YAML::Node& n) {
  bool v = false;
  if (!n.IsScalar() || !YAML::convert<bool>::decode(n, v)) throw BadValue{"expected true or false"};
  return v;
}

std::string toString(const YAML::Node& n) {
  if (!n.IsScalar()) throw BadValue{"expected a string"};
  return n.Scalar();
}

template <typename E>
E toEnum(const YAML::Node& n, const std::vector<std::pair<std::string, E>>& options) {
  std::string names;
  if (n.IsScalar()) {
    for (const auto& [name, value] : options) {
      if (n.Scalar() == name) return value;
    }
  }
  for (const auto& o : options) names += (names.empty() ? "" : "|") + o.first;
  throw BadValue{"expected one of " + names};
}

cv::Point2d toPoint(const YAML::Node& n) {
  if (!n.IsSequence() || n.size() != 2) throw BadValue{"expected [x, y]"};
  return {toDouble(n[0], -1e6, 1e6), toDouble(n[1], -1e6, 1e6)};
}

std::vector<double> toNumbers(const YAML::Node& n, const char* form, std::initializer_list<std::size_t> sizes) {
  if (!n.IsSequence() || std::find(sizes.begin(), sizes.end(), n.size()) == sizes.end()) throw BadValue{form};
  std::vector<double> out;
  for (std::size_t i = 0; i < n.size(); ++i) out.push_back(toDouble(n[i], -1e6, 1e6));
  return out;
}

std::vector<double> toCameraMatrix(const YAML::Node& n) {
  const char* form = "expected [] or [fx, 0, cx, 0, fy, cy, 0, 0, 1]";
  std::vector<double> k = toNumbers(n, form, {0, 9});
  if (k.empty()) return k;
  if (k[1] != 0.0 || k[3] != 0.0 || k[6] != 0.0 || k[7] != 0.0 || k[8] != 1.0) throw BadValue{form};
  if (!(k[0] > 0.0 && k[4] > 0.0)) throw BadValue{"fx and fy must be positive"};
  return k;
}

void addCameraKeys(std::vector<KeySpec>& k, const std::string& prefix, CameraSettings Settings::*cam) {
  k.push_back({prefix + ".width", "int [16, 8192], 640: frame width, pixels",
               [cam](const YAML::Node& n, Settings& s) { (s.*cam).width = toInt(n, 16, 8192); }});
  k.push_back({prefix + ".height", "int [16, 8192], 480: frame height, pixels",
               [cam](const YAML::Node& n, Settings& s) { (s.*cam).height = toInt(n, 16, 8192); }});
  k.push_back({prefix + ".interlaced", "bool, true: use one field of each frame",
               [cam](const YAML::Node& n, Settings& s) { (s.*cam).interlaced = toBool(n); }});
  k.push_back({prefix + ".field", "top|bottom, top: which field (top = even rows, first in time)",
               [cam](const YAML::Node& n, Settings& s) {
                 (s.*cam).field = toEnum<vision::FieldParity>(
                     n, {{"top", vision::FieldParity::top}, {"bottom", vision::FieldParity::bottom}});
               }});
  k.push_back({prefix + ".focal_length_px", "number (0, 1e5], 800 (down) / 500 (forward): f / W_pixel, frame pixels",
               [cam](const YAML::Node& n, Settings& s) {
                 (s.*cam).focal_length_px = toDouble(n, 1e-3, 1e5);
               }});
  k.push_back({prefix + ".principal_point_px", "[x, y], image centre: principal point, frame pixels",
               [cam](const YAML::Node& n, Settings& s) {
                 (s.*cam).principal_point_px = toPoint(n);
                 (s.*cam).principal_point_set = true;
               }});
}

const std::vector<KeySpec>& registry() {
  static const std::vector<KeySpec> keys = [] {
    std::vector<KeySpec> k;
    addCameraKeys(k, "down", &Settings::down);
    addCameraKeys(k, "forward", &Settings::forward);
    k.push_back({"down.camera_matrix",
                 "[fx, 0, cx, 0, fy, cy, 0, 0, 1] or [], []: camera matrix of the lens model, frame pixels "
                 "(monoalt calibrate); [] = focal_length_px and principal_point_px",
                 [](const YAML::Node& n, Settings& s) { s.down_lens.camera_matrix = toCameraMatrix(n); }});
    k.push_back({"down.dist_coeffs",
                 "[k1, k2, p1, p2(, k3)] or [], []: lens distortion (OpenCV's model); block centres and vectors "
                 "are undistorted before the direction and disparity use them; [] or zeros = none",
                 [](const YAML::Node& n, Settings& s) {
                   s.down_lens.dist_coeffs = toNumbers(n, "expected [], [k1, k2, p1, p2] or [k1, k2, p1, p2, k3]",
                                                       {0, 4, 5});
                 }});
    k.push_back({"down.block_size", "int [8, 64], 32: feature block side, grid pixels",
                 [](const YAML::Node& n, Settings& s) { s.motion.features.block_size = toInt(n, 8, 64); }});
    k.push_back({"down.sobel_threshold", "int [1, 2040], 160: edge point if |Gx|+|Gy| >= this",
                 [](const YAML::Node& n, Settings& s) { s.motion.features.sobel_threshold = toInt(n, 1, 2040); }});
    k.push_back({"down.feature_rule", "adaptive|paper, adaptive: Sobel threshold fixed (paper) or from the image",
                 [](const YAML::Node& n, Settings& s) {
                   s.motion.features.rule = toEnum<vision::FeatureRule>(
                       n, {{"adaptive", vision::FeatureRule::adaptive}, {"paper", vision::FeatureRule::paper}});
                 }});
    k.push_back({"down.min_sobel_threshold", "int [1, 2040], 40: adaptive rule floor",
                 [](const YAML::Node& n, Settings& s) { s.motion.features.min_sobel_threshold = toInt(n, 1, 2040); }});
    k.push_back({"down.feature_quantile", "number [0, 1], 0.75: adaptive rule, quantile of |Gx|+|Gy|",
                 [](const YAML::Node& n, Settings& s) { s.motion.features.adaptive_quantile = toDouble(n, 0, 1); }});
    k.push_back({"down.min_edge_points", "int [0, 4096], 30: feature block if more edge points than this",
                 [](const YAML::Node& n, Settings& s) { s.motion.features.min_edge_points = toInt(n, 0, 4096); }});
    k.push_back({"down.search_x_px", "int [1, 256], 32: horizontal search half-range, frame pixels",
                 [](const YAML::Node& n, Settings& s) { s.motion.search_x_px = toInt(n, 1, 256); }});
    k.push_back({"down.search_y_px", "int [2, 256], 32: vertical search half-range, frame pixels (16 field rows)",
                 [](const YAML::Node& n, Settings& s) { s.motion.search_y_px = toInt(n, 2, 256); }});
    k.push_back({"down.threads", "int [1, 2], 1: threads the blocks of a pair are split between (same result)",
                 [](const YAML::Node& n, Settings& s) { s.motion.threads = toInt(n, 1, 2); }});
    k.push_back({"down.subpixel", "bool, true: sub-pixel refinement of each match",
                 [](const YAML::Node& n, Settings& s) { s.motion.subpixel = toBool(n); }});
    k.push_back({"down.attitude_compensation",
                 "skyline|off|mavlink, skyline: remove the aircraft's rotation between the fields from the "
                 "vectors (roll and pitch from the forward camera's skyline, yaw from the vectors); off: "
                 "level-camera geometry as in the paper; mavlink: roll, pitch and yaw from the autopilot's "
                 "ATTITUDE on mavlink.endpoint (a pair without it: as off)",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.mode = toEnum<AttitudeSettings::Mode>(n, {{"skyline", AttitudeSettings::Mode::skyline},
                                                                        {"off", AttitudeSettings::Mode::off},
                                                                        {"mavlink", AttitudeSettings::Mode::mavlink}});
                 }});
    k.push_back({"down.rotation_source",
                 "gyro|skyline|fused, gyro: the rotation between two downward fields from the forward visual "
                 "gyro, the skyline's fixes where it fails; skyline: the skyline first, the gyro where it is "
                 "missing; fused: both where both have it, weighted by the errors of their fits",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.rotation_source = toEnum<AttitudeSettings::RotationSource>(
                       n, {{"skyline", AttitudeSettings::RotationSource::skyline},
                           {"gyro", AttitudeSettings::RotationSource::gyro},
                           {"fused", AttitudeSettings::RotationSource::fused}});
                 }});
    k.push_back({"forward.gyro", "bool, true: run the visual gyro (the rotation between forward fields) on every "
                                 "forward field",
                 [](const YAML::Node& n, Settings& s) { s.attitude.gyro = toBool(n); }});
    k.push_back({"down.gyro_yaw_sigma_deg",
                 "number [0, 1], 0.003: the forward visual gyro's yaw change over a downward pair, its 1-sigma "
                 "error; fused with the vectors' yaw where the two agree; 0: the vectors' yaw alone",
                 [](const YAML::Node& n, Settings& s) { s.attitude.gyro_yaw_sigma_deg = toDouble(n, 0.0, 1.0); }});
    k.push_back({"down.estimate_yaw", "bool, true: with attitude compensation, estimate yaw from the vectors' curl",
                 [](const YAML::Node& n, Settings& s) { s.attitude.compensation.estimate_yaw = toBool(n); }});
    k.push_back({"down.attitude_window_s",
                 "number [0.02, 1], 0.1: skyline fixes within this of a downward field are smoothed (local "
                 "quadratic); the altitude waits this long for the later fixes",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.smoothing.half_window_s = toDouble(n, 0.02, 1.0);
                   s.attitude.smoothing.max_gap_s = std::max(0.12, s.attitude.smoothing.half_window_s);
                 }});
    k.push_back({"down.attitude_wait",
                 "frame|window, frame: a downward frame waits for the forward field that covers its second "
                 "field (one forward frame, ~33 ms); window: for the skyline fixes down.attitude_window_s after it",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.wait = toEnum<AttitudeSettings::Wait>(
                       n, {{"frame", AttitudeSettings::Wait::frame}, {"window", AttitudeSettings::Wait::window}});
                 }});
    k.push_back({"down.without_skyline",
                 "level|withhold, level: a pair the skyline gives no attitude for is measured as level (yaw "
                 "removed, flagged attitude 0); withhold: no altitude while the skyline worked within 1 s or "
                 "the last rotation was faster than down.max_rate_without_skyline_deg_s",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.without_skyline = toEnum<AttitudeSettings::WithoutSkyline>(
                       n, {{"level", AttitudeSettings::WithoutSkyline::level},
                           {"withhold", AttitudeSettings::WithoutSkyline::withhold}});
                 }});
    k.push_back({"forward.level_time_s",
                 "number [0, 3600], 60: the skyline's pitch averaged over this long is the level-flight position "
                 "(a terrain skyline or the mounting, not pitch); 0: forward.mount_pitch_deg alone",
                 [](const YAML::Node& n, Settings& s) { s.attitude.level_time_s = toDouble(n, 0.0, 3600.0); }});
    k.push_back({"down.max_rate_without_skyline_deg_s",
                 "number [0, 100], 1.0: with down.without_skyline: withhold, a pair without skyline attitude has "
                 "no altitude while the skyline worked within 1 s or the last rotation measured was faster than "
                 "this; else it is measured as level (flagged attitude 0)",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.max_rate_without_skyline_deg_s = toDouble(n, 0.0, 100.0);
                 }});
    k.push_back({"forward.confirm_frames",
                 "int [1, 30], 3: skyline detections in a row (moving like a horizon) before one counts",
                 [](const YAML::Node& n, Settings& s) { s.skyline_gate.confirm_frames = toInt(n, 1, 30); }});
    k.push_back({"forward.max_roll_step_deg",
                 "number (0, 90], 5: largest roll change between consecutive frames of a confirmed skyline",
                 [](const YAML::Node& n, Settings& s) { s.skyline_gate.max_roll_step_deg = toDouble(n, 1e-3, 90.0); }});
    k.push_back({"forward.max_offset_step_px",
                 "number (0, 500], 6: largest horizon offset change between consecutive frames (the ground "
                 "moves, the horizon does not)",
                 [](const YAML::Node& n, Settings& s) { s.skyline_gate.max_offset_step_px = toDouble(n, 1e-3, 500.0); }});
    k.push_back({"forward.track_roll_tolerance_deg",
                 "number (0, 90], 1: a confirmed horizon is tracked, carried on by the visual gyro; a detection "
                 "whose roll is farther than this from the track's is refused (off_track)",
                 [](const YAML::Node& n, Settings& s) {
                   s.skyline_gate.track_roll_tolerance_deg = toDouble(n, 1e-3, 90.0);
                 }});
    k.push_back({"forward.track_offset_tolerance_px",
                 "number (0, 500], 8: ... or whose horizon offset is farther than this from the track's",
                 [](const YAML::Node& n, Settings& s) {
                   s.skyline_gate.track_offset_tolerance_px = toDouble(n, 1e-3, 500.0);
                 }});
    k.push_back({"forward.track_lost_frames",
                 "int [1, 300], 15: frames without an accepted detection before the track is dropped and the "
                 "horizon is acquired afresh (forward.confirm_frames in a row)",
                 [](const YAML::Node& n, Settings& s) { s.skyline_gate.track_lost_frames = toInt(n, 1, 300); }});
    k.push_back({"forward.mount_pitch_deg",
                 "number [-45, 45], 0: nose-up angle of the forward camera on the airframe (the level horizon "
                 "is f tan(this) below the image centre); the skyline's pitch for attitude compensation is "
                 "measured from it",
                 [](const YAML::Node& n, Settings& s) { s.attitude.forward_mount_pitch_deg = toDouble(n, -45.0, 45.0); }});
    k.push_back({"down.control_height",
                 "vertical|depth, vertical: height the pitch law uses, vertical (depth x cos tilt) or the depth "
                 "along the optical axis",
                 [](const YAML::Node& n, Settings& s) {
                   s.attitude.control_height = toEnum<AttitudeSettings::ControlHeight>(
                       n, {{"vertical", AttitudeSettings::ControlHeight::vertical},
                           {"depth", AttitudeSettings::ControlHeight::depth}});
                 }});
    k.push_back({"down.subpixel_fit", "equiangular|parabola|lucas_kanade, lucas_kanade: refinement method",
                 [](const YAML::Node& n, Settings& s) {
                   s.motion.subpixel_fit = toEnum<vision::SubpixelFit>(
                       n, {{"equiangular", vision::SubpixelFit::equiangular},
                           {"parabola", vision::SubpixelFit::parabola},
                           {"lucas_kanade", vision::SubpixelFit::lucas_kanade}});
                 }});
    k.push_back({"down.lk_presmooth_sigma", "number [0, 5], 1.5: lucas_kanade pre-smoothing, grid pixels",
                 [](const YAML::Node& n, Settings& s) { s.motion.lk_presmooth_sigma = toDouble(n, 0, 5); }});
    k.push_back({"down.trust_rule", "adaptive|paper, adaptive: SAD_min rule (a)",
                 [](const YAML::Node& n, Settings& s) {
                   s.motion.trust.rule = toEnum<vision::TrustRule>(
                       n, {{"adaptive", vision::TrustRule::adaptive}, {"paper", vision::TrustRule::paper}});
                 }});
    k.push_back({"down.epsilon", "number [0, 255], 5: paper rule (a), grey levels per pixel",
                 [](const YAML::Node& n, Settings& s) { s.motion.trust.epsilon = toDouble(n, 0, 255); }});
    k.push_back({"down.alpha", "number [0, 255], 2: rule (b), SAD_2 - SAD_min >= alpha * block area",
                 [](const YAML::Node& n, Settings& s) { s.motion.trust.alpha = toDouble(n, 0, 255); }});
    k.push_back({"down.trust_floor_ratio", "number (0, 100], 1.0: adaptive (a), SAD floor / slope, pixels",
                 [](const YAML::Node& n, Settings& s) { s.motion.trust.floor_ratio = toDouble(n, 1e-6, 100); }});
    k.push_back({"down.trust_noise_ratio", "number (0, 100], 2.5: adaptive (a), floor / frame median floor",
                 [](const YAML::Node& n, Settings& s) { s.motion.trust.noise_ratio = toDouble(n, 1e-6, 100); }});
    k.push_back({"down.trust_second_ratio", "number [0, 100], 0.5: adaptive (b), (SAD_2 - SAD_min) / slope",
                 [](const YAML::Node& n, Settings& s) { s.motion.trust.second_ratio = toDouble(n, 0, 100); }});
    k.push_back({"down.second_sad", "as_needed|exact, as_needed: SAD_2 found as far as rule (b) needs it, or always",
                 [](const YAML::Node& n, Settings& s) {
                   s.motion.exact_second_sad = toEnum<bool>(n, {{"as_needed", false}, {"exact", true}});
                 }});
    k.push_back({"down.direction_tolerance_deg", "number (0, 45], 2: direction vectors within this of theta_max",
                 [](const YAML::Node& n, Settings& s) { s.motion.direction.tolerance_deg = toDouble(n, 1e-3, 45); }});
    k.push_back({"down.disparity_model", "quadratic|plane|paper, quadratic: robust quadratic surface or plane at the centre, or a low quantile",
                 [](const YAML::Node& n, Settings& s) {
                   s.altitude.disparity.model = toEnum<altitude::DisparityModel>(
                       n, {{"plane", altitude::DisparityModel::plane},
                           {"quadratic", altitude::DisparityModel::quadratic},
                           {"paper", altitude::DisparityModel::paper}});
                 }});
    k.push_back({"down.disparity_quantile", "number [0, 1], 0.2: paper model quantile",
                 [](const YAML::Node& n, Settings& s) { s.altitude.disparity.quantile = toDouble(n, 0, 1); }});
    k.push_back({"down.filter", "none|median5|kalman, kalman: altitude filter (raw always logged)",
                 [](const YAML::Node& n, Settings& s) {
                   s.altitude.filter.kind = toEnum<altitude::FilterKind>(
                       n, {{"none", altitude::FilterKind::none},
                           {"median5", altitude::FilterKind::median5},
                           {"kalman", altitude::FilterKind::kalman}});
                 }});
    k.push_back({"down.min_altitude_m", "number [0, 100000], 1: an altitude below this is implausible, never valid",
                 [](const YAML::Node& n, Settings& s) { s.altitude.min_altitude_m = toDouble(n, 0, 1e5); }});
    k.push_back({"down.max_altitude_m",
                 "number (0, 100000], 1000: an altitude above this is implausible, never valid (a disparity too "
                 "small for the GPS baseline)",
                 [](const YAML::Node& n, Settings& s) { s.altitude.max_altitude_m = toDouble(n, 1e-3, 1e5); }});
    k.push_back({"down.calibration_table", "path, empty: CSV baseline_m,detected_m,actual_m (SPEC section 6)",
                 [](const YAML::Node& n, Settings& s) { s.calibration_table_path = toString(n); }});
    k.push_back({"gps.speed_source", "fused|geodesic|receiver, fused: ground speed source",
                 [](const YAML::Node& n, Settings& s) {
                   s.speed.source = toEnum<gps::SpeedSource>(n, {{"fused", gps::SpeedSource::fused},
                                                                  {"geodesic", gps::SpeedSource::geodesic},
                                                                  {"receiver", gps::SpeedSource::receiver}});
                 }});
    k.push_back({"gps.window_s", "number (0, 10], 0.5: geodesic sliding window",
                 [](const YAML::Node& n, Settings& s) { s.speed.window_s = toDouble(n, 1e-3, 10); }});
    k.push_back({"gps.accel_noise_mps2", "number (0, 100], see code: fused filter process noise (white acceleration)",
                 [](const YAML::Node& n, Settings& s) { s.speed.accel_noise_mps2 = toDouble(n, 1e-6, 100); }});
    k.push_back({"gps.position_sigma_m", "number (0, 1000], 2.0: fused filter position measurement sigma",
                 [](const YAML::Node& n, Settings& s) { s.speed.position_sigma_m = toDouble(n, 1e-6, 1000); }});
    k.push_back({"gps.speed_sigma_mps", "number (0, 100], 0.05: fused filter receiver speed sigma",
                 [](const YAML::Node& n, Settings& s) { s.speed.speed_sigma_mps = toDouble(n, 1e-6, 100); }});
    k.push_back({"gps.speed_latency_s",
                 "number [0, 2], 0: fused: the receiver's speed and course are this much older than its position",
                 [](const YAML::Node& n, Settings& s) { s.speed.speed_latency_s = toDouble(n, 0.0, 2.0); }});
    k.push_back({"gps.manoeuvre_snap_noise_mps4",
                 "number [0, 100], 1.5: fused: white-snap noise of the agile (manoeuvre) model beside the "
                 "smooth one; 0: the smooth model alone (the rule before issue 14)",
                 [](const YAML::Node& n, Settings& s) { s.speed.manoeuvre_snap_noise_mps4 = toDouble(n, 0.0, 100.0); }});
    k.push_back({"gps.manoeuvre_switch_rate_hz",
                 "number [0, 10], 0.02: fused: how often the flight is taken to switch between steady and "
                 "manoeuvring, per second",
                 [](const YAML::Node& n, Settings& s) { s.speed.manoeuvre_switch_rate_hz = toDouble(n, 0.0, 10.0); }});
    k.push_back({"gps.max_age_s", "number (0, 60], 1.0: older GPS speed is stale",
                 [](const YAML::Node& n, Settings& s) { s.speed.max_age_s = toDouble(n, 1e-3, 60); }});
    k.push_back({"gps.min_speed_mps", "number [0, 100], 3.0: no altitude below this ground speed",
                 [](const YAML::Node& n, Settings& s) { s.altitude.min_speed_mps = toDouble(n, 0, 100); }});
    k.push_back({"gps.max_speed_mps",
                 "number [1, 1000], 60: an NMEA epoch whose speed over ground is above this is rejected (no "
                 "small fixed-wing flies it)",
                 [](const YAML::Node& n, Settings& s) { s.gps_plausibility.max_speed_mps = toDouble(n, 1, 1000); }});
    k.push_back({"gps.max_accel_mps2",
                 "number [0.1, 1000], 15: an NMEA epoch whose speed changed faster than this since the last "
                 "accepted one is rejected",
                 [](const YAML::Node& n, Settings& s) { s.gps_plausibility.max_accel_mps2 = toDouble(n, 0.1, 1000); }});
    k.push_back({"gps.jump_margin_m",
                 "number [0, 10000], 20: an NMEA epoch whose position moved more than gps.max_speed_mps times "
                 "the time since the last accepted position plus this is rejected",
                 [](const YAML::Node& n, Settings& s) { s.gps_plausibility.jump_margin_m = toDouble(n, 0, 10000); }});
    k.push_back({"gps.source",
                 "gpsd|nmea_log, gpsd: where the live daemon's fixes come from, a running gpsd or the NMEA log "
                 "gps.nmea_log, each epoch handed out when its time comes on the session clock (--from-bundle: "
                 "the recorded time)",
                 [](const YAML::Node& n, Settings& s) {
                   s.gps_source = toEnum<gpsd::GpsSourceKind>(
                       n, {{"gpsd", gpsd::GpsSourceKind::gpsd}, {"nmea_log", gpsd::GpsSourceKind::nmea_log}});
                 }});
    k.push_back({"gps.nmea_log", "path, empty (--from-bundle: the bundle's gps.nmea): the log of gps.source: nmea_log",
                 [](const YAML::Node& n, Settings& s) { s.gps_nmea_log = toString(n); }});
    k.push_back({"gps.host", "string, localhost: gpsd host (live)",
                 [](const YAML::Node& n, Settings& s) { s.gps_host = toString(n); }});
    k.push_back({"gps.port", "int [1, 65535], 2947: gpsd port (live)",
                 [](const YAML::Node& n, Settings& s) { s.gps_port = toInt(n, 1, 65535); }});
    k.push_back({"control.target_altitude_m", "number [1, 1000], 30: target height above ground",
                 [](const YAML::Node& n, Settings& s) { s.control.pitch.target_altitude_m = toDouble(n, 1, 1000); }});
    k.push_back({"control.roll_gain_v_per_deg", "number [0, 1], 0.05: roll P gain",
                 [](const YAML::Node& n, Settings& s) { s.control.roll.gain_v_per_deg = toDouble(n, 0, 1); }});
    k.push_back({"control.pitch_invert", "bool, false: pitch servo polarity",
                 [](const YAML::Node& n, Settings& s) { s.control.pitch.invert = toBool(n); }});
    k.push_back({"control.roll_invert", "bool, false: roll servo polarity",
                 [](const YAML::Node& n, Settings& s) { s.control.roll.invert = toBool(n); }});
    k.push_back({"failsafe.altitude_timeout_s", "number (0, 60], 0.5: pitch neutral without valid altitude",
                 [](const YAML::Node& n, Settings& s) { s.control.altitude_timeout_s = toDouble(n, 1e-3, 60); }});
    k.push_back({"failsafe.skyline_timeout_s", "number (0, 60], 0.5: roll neutral without valid skyline",
                 [](const YAML::Node& n, Settings& s) { s.control.skyline_timeout_s = toDouble(n, 1e-3, 60); }});
    // --- live daemon (issue 4): accepted by replay too, so one config file serves both ---
    for (const auto& [prefix, member] : {std::pair{"capture.down", &Settings::LiveSettings::down},
                                         std::pair{"capture.forward", &Settings::LiveSettings::forward}}) {
      const std::string p = prefix;
      const auto stream = member;
      k.push_back({p + ".source", "v4l2|file|none, v4l2: capture card, recorded video played in real time, or no camera",
                   [stream](const YAML::Node& n, Settings& s) {
                     (s.live.*stream).source = toEnum<capture::SourceKind>(n, {{"v4l2", capture::SourceKind::v4l2},
                                                                              {"file", capture::SourceKind::file},
                                                                              {"none", capture::SourceKind::none}});
                   }});
      k.push_back({p + ".device", "path, /dev/video0 (down) / /dev/video1 (forward): V4L2 device",
                   [stream](const YAML::Node& n, Settings& s) { (s.live.*stream).device = toString(n); }});
      k.push_back({p + ".input", "int [0, 255], 0: V4L2 input (composite, S-video...)",
                   [stream](const YAML::Node& n, Settings& s) { (s.live.*stream).input = toInt(n, 0, 255); }});
      k.push_back({p + ".pixel_format", "YUYV|GREY, YUYV: V4L2 pixel format",
                   [stream](const YAML::Node& n, Settings& s) {
                     (s.live.*stream).pixel_format = toEnum<capture::PixelFormat>(
                         n, {{"YUYV", capture::PixelFormat::yuyv}, {"GREY", capture::PixelFormat::grey}});
                   }});
      k.push_back({p + ".video", "path: file source video (down.mkv)",
                   [stream](const YAML::Node& n, Settings& s) { (s.live.*stream).video = toString(n); }});
      k.push_back({p + ".frames_csv", "path: file source frames CSV (down.csv)",
                   [stream](const YAML::Node& n, Settings& s) { (s.live.*stream).frames_csv = toString(n); }});
    }
    k.push_back({"capture.stall_alarm_s",
                 "number [0, 60], 1.0: an open capture source (card or file) that delivers no frame for this long "
                 "raises its camera alarm and shows DOWN (0: never)",
                 [](const YAML::Node& n, Settings& s) { s.live.stall_alarm_s = toDouble(n, 0, 60); }});
    k.push_back({"dac.kind", "comedi|csv, comedi: D/A card or a CSV file of every sample",
                 [](const YAML::Node& n, Settings& s) {
                   s.live.dac_kind = toEnum<dac::DacKind>(n, {{"comedi", dac::DacKind::comedi}, {"csv", dac::DacKind::csv}});
                 }});
    k.push_back({"dac.device", "path, /dev/comedi0: comedi device",
                 [](const YAML::Node& n, Settings& s) { s.live.dac_device = toString(n); }});
    k.push_back({"dac.pitch_channel", "int [0, 255], 0: analog output channel for pitch",
                 [](const YAML::Node& n, Settings& s) { s.live.pitch_channel = toInt(n, 0, 255); }});
    k.push_back({"dac.roll_channel", "int [0, 255], 1: analog output channel for roll",
                 [](const YAML::Node& n, Settings& s) { s.live.roll_channel = toInt(n, 0, 255); }});
    k.push_back({"dac.csv_path", "path: csv D/A output file (header utc,mode,pitch_v,roll_v)",
                 [](const YAML::Node& n, Settings& s) { s.live.dac_csv_path = toString(n); }});
    k.push_back({"control.socket", "path, $XDG_RUNTIME_DIR/monoalt.sock: Unix socket of monoalt ctl",
                 [](const YAML::Node& n, Settings& s) { s.live.socket = toString(n); }});
    k.push_back({"control.mode_input_channel", "int [-1, 255], -1: comedi digital input line for AUTO (-1: none)",
                 [](const YAML::Node& n, Settings& s) { s.live.mode_input_channel = toInt(n, -1, 255); }});
    k.push_back({"log.file", "path, empty: rotating log file of the daemon (empty: console only)",
                 [](const YAML::Node& n, Settings& s) { s.live.log_file = toString(n); }});
    k.push_back({"record.codec",
                 "ffvhuff|ffv1, ffvhuff: lossless codec of the videos --record writes; ffvhuff keeps the daemon "
                 "under 100 MB (FFmpeg 5.1's FFV1 encoder holds ~48 MB per camera), its files are ~1.5x FFV1's",
                 [](const YAML::Node& n, Settings& s) {
                   s.live.record_codec = toEnum<capture::VideoCodec>(
                       n, {{"ffvhuff", capture::VideoCodec::ffvhuff}, {"ffv1", capture::VideoCodec::ffv1}});
                 }});
    // --- end live daemon ---
    k.push_back({"mavlink.endpoint",
                 "udp:HOST:PORT, empty (off): where the daemon sends MAVLink 2 HEARTBEAT (1 Hz) and a "
                 "DISTANCE_SENSOR per valid pair (downward rangefinder for ArduPilot/PX4/QGroundControl)",
                 [](const YAML::Node& n, Settings& s) {
                   const std::string text = toString(n);
                   std::string why;
                   if (!text.empty() && !parseUdpEndpoint(text, why)) throw BadValue{why};
                   s.mavlink.endpoint = text;
                 }});
    k.push_back({"mavlink.system_id",
                 "int [1, 255], 1: MAVLink system id (the aircraft's: the rangefinder is one of "
                 "its components)",
                 [](const YAML::Node& n, Settings& s) { s.mavlink.system_id = toInt(n, 1, 255); }});
    k.push_back({"mavlink.component_id", "int [1, 255], 158: MAVLink component id (158 = MAV_COMP_ID_PERIPHERAL)",
                 [](const YAML::Node& n, Settings& s) { s.mavlink.component_id = toInt(n, 1, 255); }});
    return k;
  }();
  return keys;
}

void flatten(const YAML::Node& node, const std::string& prefix, const std::string& source,
             std::vector<SettingsLoader::Entry>& out) {
  if (node.IsMap()) {
    for (const auto& kv : node) {
      // A mapping or sequence as a key ("{[a]: 1}", "? {b: c}") names no setting; as<std::string>
      // would throw yaml-cpp's BadConversion, which names neither the file nor the key.
      if (!kv.first.IsScalar()) {
        throw ConfigError(source + ":" + std::to_string(kv.first.Mark().line + 1) + ": key " +
                          (prefix.empty() ? "at the top level" : "under '" + prefix + "'") +
                          " is not a name: " + scalarText(kv.first));
      }
      const std::string key = kv.first.Scalar();
      flatten(kv.second, prefix.empty() ? key : prefix + "." + key, source, out);
    }
  } else if (!prefix.empty()) {
    out.push_back({prefix, scalarText(node), source});
  }
}

// readTextFile's error as a ConfigError, which the commands report as a configuration problem.
std::string readConfigText(const std::string& path, const std::string& what) {
  try {
    return readTextFile(path, what);
  } catch (const std::runtime_error& e) {
    throw ConfigError(e.what());
  }
}

}  // namespace

altitude::CalibrationTable loadCalibrationTable(const Settings& settings) {
  const std::string& path = settings.calibration_table_path;
  if (path.empty()) return {};
  return altitude::CalibrationTable::parseCsv(readConfigText(path, "calibration table (down.calibration_table)"),
                                              path);
}

void SettingsLoader::addYaml(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ":" + std::to_string(e.mark.line + 1) + ": YAML error: " + e.msg);
  }
  if (root.IsNull()) return;
  if (!root.IsMap()) throw ConfigError(source + ": expected a mapping of keys at the top level");
  flatten(root, "", source, entries_);
}

void SettingsLoader::addFile(const std::string& path) { addYaml(readConfigText(path, "config file"), path); }

namespace {
constexpr const char* kSetSource = "--set";
}  // namespace

void SettingsLoader::addOverride(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) {
    throw ConfigError("--set " + assignment + ": expected KEY=VALUE, e.g. down.focal_length_px=812");
  }
  entries_.push_back({assignment.substr(0, eq), assignment.substr(eq + 1), kSetSource});
}

Settings SettingsLoader::load() const {
  warnings_.clear();
  std::map<std::string, const KeySpec*> specs;
  for (const auto& k : registry()) specs.emplace(k.key, &k);
  Settings s;
  for (const Entry& e : entries_) {
    auto it = specs.find(e.key);
    if (it == specs.end()) {
      // A map under a known key ("interlaced: {a: 1}") is a wrong type, not an unknown key.
      for (auto dot = e.key.rfind('.'); dot != std::string::npos; dot = e.key.rfind('.', dot - 1)) {
        const std::string prefix = e.key.substr(0, dot);
        if (specs.count(prefix) != 0) {
          throw ConfigError(e.source + ": key '" + prefix + "': expected a value, got a mapping");
        }
        if (dot == 0) break;
      }
      // A file may carry keys of another version (a warning); a key typed on the command line is
      // meant to act, so a misspelt one is an error rather than a run without it.
      if (e.source == kSetSource) throw ConfigError(e.source + ": unknown key '" + e.key + "'");
      warnings_.push_back(e.source + ": unknown key '" + e.key + "' ignored");
      continue;
    }
    YAML::Node value;
    try {
      value = YAML::Load(e.value);
    } catch (const YAML::Exception&) {
      throw ConfigError(e.source + ": key '" + e.key + "': cannot parse value '" + e.value + "'");
    }
    try {
      it->second->apply(value, s);
    } catch (const BadValue& bad) {
      throw ConfigError(e.source + ": key '" + e.key + "': " + bad.what + ", got '" + e.value + "'");
    }
  }
  s.finalise();
  // The focal length of eq. 3 and the lens model's are two keys: a fragment of monoalt calibrate
  // sets both, an edit by hand may leave one behind.
  const std::vector<double>& k = s.down_lens.camera_matrix;
  if (k.size() == 9) {
    const double f = 0.5 * (k[0] + k[4]);
    if (std::abs(s.down.focal_length_px - f) > 0.01 * f) {
      std::ostringstream os;
      os << "down.focal_length_px " << s.down.focal_length_px << " differs from down.camera_matrix's " << f
         << " by more than 1%";
      warnings_.push_back(os.str());
    }
  }
  return s;
}

capture::CaptureConfig captureConfig(const Settings::StreamCapture& stream, const CameraSettings& camera) {
  capture::CaptureConfig c;
  c.kind = stream.source;
  c.device = stream.device;
  c.input = stream.input;
  c.pixel_format = stream.pixel_format;
  c.width = camera.width;
  c.height = camera.height;
  c.video = stream.video;
  c.frames_csv = stream.frames_csv;
  return c;
}

dac::DacConfig dacConfig(const Settings& settings) {
  const Settings::LiveSettings& l = settings.live;
  dac::DacConfig c;
  c.kind = l.dac_kind;
  c.device = l.dac_device;
  c.pitch_channel = l.pitch_channel;
  c.roll_channel = l.roll_channel;
  c.csv_path = l.dac_csv_path;
  c.mode_input_channel = l.mode_input_channel;
  return c;
}

gpsd::GpsConfig gpsConfig(const Settings& settings) {
  gpsd::GpsConfig c;
  c.kind = settings.gps_source;
  c.host = settings.gps_host;
  c.port = settings.gps_port;
  c.reconnect_s = 0.5;  // the daemon's retry (operator guide: "reconnects every 0.5 s")
  c.nmea_log = settings.gps_nmea_log;
  c.nmea.plausibility = settings.gps_plausibility;
  return c;
}

std::optional<MavlinkConfig> mavlinkConfig(const Settings& settings) {
  if (settings.mavlink.endpoint.empty()) {
    if (settings.attitude.mode == AttitudeSettings::Mode::mavlink) {
      throw ConfigError(
          "down.attitude_compensation: mavlink needs mavlink.endpoint (the link the autopilot's "
          "ATTITUDE comes back on)");
    }
    return std::nullopt;
  }
  std::string why;
  const std::optional<UdpEndpoint> endpoint = parseUdpEndpoint(settings.mavlink.endpoint, why);
  if (!endpoint) throw ConfigError("mavlink.endpoint: " + why + ", got '" + settings.mavlink.endpoint + "'");
  MavlinkConfig c;
  c.endpoint = *endpoint;
  c.system_id = static_cast<std::uint8_t>(settings.mavlink.system_id);
  c.component_id = static_cast<std::uint8_t>(settings.mavlink.component_id);
  c.min_distance_m = settings.altitude.min_altitude_m;
  c.max_distance_m = settings.altitude.max_altitude_m;
  return c;
}

std::vector<std::string> knownKeys() {
  std::vector<std::string> out;
  for (const auto& k : registry()) out.push_back(k.key + ": " + k.doc);
  return out;
}

}  // namespace monoalt::runtime
