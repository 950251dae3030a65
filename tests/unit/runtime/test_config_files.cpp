// The shipped configs against the built-in defaults: config/monoalt.yaml says every value in it is
// the default, config/field.yaml that it sets only what a field station changes. Both are loaded
// through the real SettingsLoader and compared key by key (every key of knownKeys()) with loading
// nothing, so a default changed in code, or a value changed in a file, without the other fails here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <set>
#include <string>
#include <type_traits>
#include <vector>

#include "monoalt/runtime/settings.hpp"
#include "monoalt/runtime/text_file.hpp"

namespace monoalt::runtime {
namespace {

std::string text(double v) {
  // 17 significant digits: two doubles print alike only if they are the same double.
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}
std::string text(int v) { return std::to_string(v); }
std::string text(bool v) { return v ? "true" : "false"; }
std::string text(const std::string& v) { return "\"" + v + "\""; }
// Appends, not a chain of operator+: GCC 12 warns (-Wrestrict, falsely) on the chain here.
std::string text(cv::Point2d p) {
  std::string out = "[";
  out += text(p.x);
  out += ", ";
  out += text(p.y);
  out += "]";
  return out;
}
std::string text(const std::vector<double>& values) {
  std::string out = "[";
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ", ";
    out += text(values[i]);
  }
  out += "]";
  return out;
}
template <typename E>
  requires std::is_enum_v<E>
std::string text(E e) {
  return "enum " + std::to_string(static_cast<long long>(e));
}

void addCamera(std::map<std::string, std::string>& out, const std::string& prefix, const CameraSettings& c) {
  out[prefix + ".width"] = text(c.width);
  out[prefix + ".height"] = text(c.height);
  out[prefix + ".interlaced"] = text(c.interlaced);
  out[prefix + ".field"] = text(c.field);
  out[prefix + ".focal_length_px"] = text(c.focal_length_px);
  out[prefix + ".principal_point_px"] = text(c.principal_point_px);
  out[prefix + ".principal_point_px"] += c.principal_point_set ? " set" : " centre";
}

void addStream(std::map<std::string, std::string>& out, const std::string& prefix,
               const Settings::StreamCapture& c) {
  out[prefix + ".source"] = text(c.source);
  out[prefix + ".device"] = text(c.device);
  out[prefix + ".input"] = text(c.input);
  out[prefix + ".pixel_format"] = text(c.pixel_format);
  out[prefix + ".video"] = text(c.video);
  out[prefix + ".frames_csv"] = text(c.frames_csv);
}

// What each configuration key sets in `s`, as text, by key. Every field a key writes is here (a
// key that sets two fields shows both), so equal maps mean the same Settings as far as any file
// can make them differ.
std::map<std::string, std::string> valuesByKey(const Settings& s) {
  std::map<std::string, std::string> v;
  addCamera(v, "down", s.down);
  addCamera(v, "forward", s.forward);
  v["down.camera_matrix"] = text(s.down_lens.camera_matrix);
  v["down.dist_coeffs"] = text(s.down_lens.dist_coeffs);
  v["down.block_size"] = text(s.motion.features.block_size);
  v["down.sobel_threshold"] = text(s.motion.features.sobel_threshold);
  v["down.feature_rule"] = text(s.motion.features.rule);
  v["down.min_sobel_threshold"] = text(s.motion.features.min_sobel_threshold);
  v["down.feature_quantile"] = text(s.motion.features.adaptive_quantile);
  v["down.min_edge_points"] = text(s.motion.features.min_edge_points);
  v["down.search_x_px"] = text(s.motion.search_x_px);
  v["down.search_y_px"] = text(s.motion.search_y_px);
  v["down.threads"] = text(s.motion.threads);
  v["down.subpixel"] = text(s.motion.subpixel);
  v["down.subpixel_fit"] = text(s.motion.subpixel_fit);
  v["down.lk_presmooth_sigma"] = text(s.motion.lk_presmooth_sigma);
  v["down.attitude_compensation"] = text(s.attitude.mode);
  v["down.estimate_yaw"] = text(s.attitude.compensation.estimate_yaw);
  v["down.gyro_yaw_sigma_deg"] = text(s.attitude.gyro_yaw_sigma_deg);
  v["down.attitude_window_s"] =
      text(s.attitude.smoothing.half_window_s) + " gap " + text(s.attitude.smoothing.max_gap_s);
  v["down.max_rate_without_skyline_deg_s"] = text(s.attitude.max_rate_without_skyline_deg_s);
  v["down.attitude_wait"] = text(s.attitude.wait);
  v["down.without_skyline"] = text(s.attitude.without_skyline);
  v["down.rotation_source"] = text(s.attitude.rotation_source);
  v["forward.gyro"] = text(s.attitude.gyro);
  v["down.control_height"] = text(s.attitude.control_height);
  v["down.trust_rule"] = text(s.motion.trust.rule);
  v["down.epsilon"] = text(s.motion.trust.epsilon);
  v["down.alpha"] = text(s.motion.trust.alpha);
  v["down.trust_floor_ratio"] = text(s.motion.trust.floor_ratio);
  v["down.trust_noise_ratio"] = text(s.motion.trust.noise_ratio);
  v["down.trust_second_ratio"] = text(s.motion.trust.second_ratio);
  v["down.second_sad"] = text(s.motion.exact_second_sad);
  v["down.direction_tolerance_deg"] = text(s.motion.direction.tolerance_deg);
  v["down.disparity_model"] = text(s.altitude.disparity.model);
  v["down.disparity_quantile"] = text(s.altitude.disparity.quantile);
  v["down.filter"] = text(s.altitude.filter.kind);
  v["down.min_altitude_m"] = text(s.altitude.min_altitude_m);
  v["down.max_altitude_m"] = text(s.altitude.max_altitude_m);
  v["down.calibration_table"] = text(s.calibration_table_path);
  v["forward.confirm_frames"] = text(s.skyline_gate.confirm_frames);
  v["forward.max_roll_step_deg"] = text(s.skyline_gate.max_roll_step_deg);
  v["forward.max_offset_step_px"] = text(s.skyline_gate.max_offset_step_px);
  v["forward.track_roll_tolerance_deg"] = text(s.skyline_gate.track_roll_tolerance_deg);
  v["forward.track_offset_tolerance_px"] = text(s.skyline_gate.track_offset_tolerance_px);
  v["forward.track_lost_frames"] = text(s.skyline_gate.track_lost_frames);
  v["forward.mount_pitch_deg"] = text(s.attitude.forward_mount_pitch_deg);
  v["forward.level_time_s"] = text(s.attitude.level_time_s);
  v["gps.speed_source"] = text(s.speed.source);
  v["gps.window_s"] = text(s.speed.window_s);
  v["gps.accel_noise_mps2"] = text(s.speed.accel_noise_mps2);
  v["gps.position_sigma_m"] = text(s.speed.position_sigma_m);
  v["gps.speed_sigma_mps"] = text(s.speed.speed_sigma_mps);
  v["gps.speed_latency_s"] = text(s.speed.speed_latency_s);
  v["gps.manoeuvre_snap_noise_mps4"] = text(s.speed.manoeuvre_snap_noise_mps4);
  v["gps.manoeuvre_switch_rate_hz"] = text(s.speed.manoeuvre_switch_rate_hz);
  v["gps.max_age_s"] = text(s.speed.max_age_s);
  v["gps.min_speed_mps"] = text(s.altitude.min_speed_mps);
  v["gps.max_speed_mps"] = text(s.gps_plausibility.max_speed_mps);
  v["gps.max_accel_mps2"] = text(s.gps_plausibility.max_accel_mps2);
  v["gps.jump_margin_m"] = text(s.gps_plausibility.jump_margin_m);
  v["gps.source"] = text(s.gps_source);
  v["gps.host"] = text(s.gps_host);
  v["gps.port"] = text(s.gps_port);
  v["gps.nmea_log"] = text(s.gps_nmea_log);
  v["control.target_altitude_m"] = text(s.control.pitch.target_altitude_m);
  v["control.roll_gain_v_per_deg"] = text(s.control.roll.gain_v_per_deg);
  v["control.pitch_invert"] = text(s.control.pitch.invert);
  v["control.roll_invert"] = text(s.control.roll.invert);
  v["failsafe.altitude_timeout_s"] = text(s.control.altitude_timeout_s);
  v["failsafe.skyline_timeout_s"] = text(s.control.skyline_timeout_s);
  addStream(v, "capture.down", s.live.down);
  addStream(v, "capture.forward", s.live.forward);
  v["capture.stall_alarm_s"] = text(s.live.stall_alarm_s);
  v["dac.kind"] = text(s.live.dac_kind);
  v["dac.device"] = text(s.live.dac_device);
  v["dac.pitch_channel"] = text(s.live.pitch_channel);
  v["dac.roll_channel"] = text(s.live.roll_channel);
  v["dac.csv_path"] = text(s.live.dac_csv_path);
  v["control.socket"] = text(s.live.socket);
  v["control.mode_input_channel"] = text(s.live.mode_input_channel);
  v["log.file"] = text(s.live.log_file);
  v["record.codec"] = text(s.live.record_codec);
  v["mavlink.endpoint"] = text(s.mavlink.endpoint);
  v["mavlink.system_id"] = text(s.mavlink.system_id);
  v["mavlink.component_id"] = text(s.mavlink.component_id);
  return v;
}

std::set<std::string> knownKeyNames() {
  std::set<std::string> names;
  for (const std::string& entry : knownKeys()) names.insert(entry.substr(0, entry.find(": ")));
  return names;
}

std::string configPath(const std::string& name) { return std::string(MONOALT_CONFIG_DIR) + "/" + name; }

// The keys whose value in config/NAME differs from the built-in default, with both values.
std::map<std::string, std::string> differencesFromDefaults(const std::string& name) {
  SettingsLoader loader;
  loader.addFile(configPath(name));
  const Settings file = loader.load();
  EXPECT_TRUE(loader.warnings().empty()) << name << ": " << loader.warnings().front();
  const auto from_file = valuesByKey(file);
  const auto defaults = valuesByKey(SettingsLoader().load());
  std::map<std::string, std::string> diff;
  for (const auto& [key, value] : from_file) {
    if (value != defaults.at(key)) diff[key] = value + " (default " + defaults.at(key) + ")";
  }
  return diff;
}

std::string listed(const std::map<std::string, std::string>& diff) {
  std::string out;
  for (const auto& [key, value] : diff) out += "\n  " + key + " = " + value;
  return out;
}

// The dotted keys a YAML file names in block style, commented-out ones included ("  # video:
// ..." documents capture.<stream>.video): a line "INDENT[# ]name:" nests under the last line of
// smaller indentation. Enough for config/monoalt.yaml, which is written that way.
std::set<std::string> documentedKeys(const std::string& yaml) {
  std::set<std::string> keys;
  std::vector<std::pair<std::size_t, std::string>> parents;  // (indentation, name)
  std::size_t pos = 0;
  while (pos < yaml.size()) {
    const std::size_t end = std::min(yaml.find('\n', pos), yaml.size());
    const std::string line = yaml.substr(pos, end - pos);
    pos = end + 1;
    const std::size_t indent = line.find_first_not_of(' ');
    if (indent == std::string::npos) continue;
    std::size_t at = indent;
    if (line[at] == '#') {
      at = line.find_first_not_of(' ', at + 1);
      if (at == std::string::npos) continue;
    }
    const std::size_t colon = line.find(':', at);
    if (colon == std::string::npos) continue;
    const std::string name = line.substr(at, colon - at);
    if (name.empty() || name.find_first_not_of("abcdefghijklmnopqrstuvwxyz_0123456789") != std::string::npos) {
      continue;  // prose in a comment, not a key
    }
    while (!parents.empty() && parents.back().first >= indent) parents.pop_back();
    std::string key;
    for (const auto& p : parents) key += p.second + ".";
    key += name;
    keys.insert(key);
    if (line[indent] != '#') parents.emplace_back(indent, name);
  }
  return keys;
}

TEST(ConfigFiles, EveryKeyOfTheSettingsIsCompared) {
  // valuesByKey must follow the registry: a new key fails here until it is compared too.
  std::set<std::string> compared;
  for (const auto& [key, value] : valuesByKey(SettingsLoader().load())) compared.insert(key);
  EXPECT_EQ(compared, knownKeyNames());
}

TEST(ConfigFiles, ExampleConfigHoldsTheBuiltInDefaults) {
  // config/monoalt.yaml: "Every value below is the built-in default." No exception.
  const auto diff = differencesFromDefaults("monoalt.yaml");
  EXPECT_TRUE(diff.empty()) << "config/monoalt.yaml differs from the defaults at:" << listed(diff);
}

TEST(ConfigFiles, ExampleConfigDocumentsEveryKey) {
  // "every key, with its unit, range and default": set, or shown commented out.
  const std::set<std::string> documented = documentedKeys(readTextFile(configPath("monoalt.yaml"), "config"));
  for (const std::string& key : knownKeyNames()) {
    EXPECT_EQ(documented.count(key), 1u) << "not in config/monoalt.yaml: " << key;
  }
}

TEST(ConfigFiles, FieldConfigDiffersOnlyWhereItSaysSo) {
  // config/field.yaml names the keys checked before a flight with their default values; what it
  // changes (its header says so) is the udev names of the capture cards and the log file.
  const std::map<std::string, std::string> expected = {
      {"capture.down.device", "\"/dev/monoalt-down\" (default \"/dev/video0\")"},
      {"capture.forward.device", "\"/dev/monoalt-forward\" (default \"/dev/video1\")"},
      {"log.file", "\"/var/log/monoalt/monoalt.log\" (default \"\")"},
  };
  const auto diff = differencesFromDefaults("field.yaml");
  EXPECT_EQ(diff, expected) << "config/field.yaml differs from the defaults at:" << listed(diff);
}

TEST(ConfigFiles, TheComparisonSeesAChangedValue) {
  // The comparison itself: a value off its default, in a file or on the command line, shows.
  SettingsLoader loader;
  loader.addYaml("down:\n  attitude_window_s: 0.2\n", "test.yaml");
  loader.addOverride("capture.forward.input=1");
  const auto changed = valuesByKey(loader.load());
  const auto defaults = valuesByKey(SettingsLoader().load());
  std::set<std::string> differing;
  for (const auto& [key, value] : changed) {
    if (value != defaults.at(key)) differing.insert(key);
  }
  EXPECT_EQ(differing, (std::set<std::string>{"down.attitude_window_s", "capture.forward.input"}));
}

}  // namespace
}  // namespace monoalt::runtime
