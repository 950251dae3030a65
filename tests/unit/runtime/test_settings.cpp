// SettingsLoader: SPEC section 8 (defaults < flight.yaml < --config < --set) and section 11
// (one-line errors naming the source and key; unknown keys are warnings).
#include <gtest/gtest.h>

#include "support/process.hpp"
#include "support/test_data.hpp"

#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "monoalt/runtime/settings.hpp"

namespace monoalt::runtime {
namespace {

namespace fs = std::filesystem;

// Scratch directory under the build tree, one per test.
fs::path scratchDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return test::scratchDir("runtime_settings/" + std::string(info->test_suite_name()) + "." + info->name());
}

std::string writeText(const fs::path& path, const std::string& text) { return test::writeFile(path.string(), text); }

// The ConfigError message of load() (or of addYaml / addOverride when `stage` throws).
template <typename F>
std::string configErrorOf(F&& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected ConfigError, got another exception: " << e.what();
    return {};
  }
  ADD_FAILURE() << "expected ConfigError, nothing was thrown";
  return {};
}

std::string loadError(const std::string& yaml, const std::string& source = "test.yaml") {
  return configErrorOf([&] {
    SettingsLoader l;
    l.addYaml(yaml, source);
    (void)l.load();
  });
}

std::string overrideError(const std::string& assignment) {
  return configErrorOf([&] {
    SettingsLoader l;
    l.addOverride(assignment);
    (void)l.load();
  });
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

void expectOneLine(const std::string& msg) {
  EXPECT_FALSE(msg.empty());
  EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// Defaults

TEST(SettingsDefaults, EqualSpecValues) {
  const Settings s = SettingsLoader().load();
  EXPECT_EQ(s.down.width, 640);
  EXPECT_EQ(s.down.height, 480);
  EXPECT_DOUBLE_EQ(s.down.focal_length_px, 800.0);
  EXPECT_EQ(s.down.field, vision::FieldParity::top);
  EXPECT_TRUE(s.down.interlaced);
  EXPECT_DOUBLE_EQ(s.forward.focal_length_px, 500.0);
  EXPECT_EQ(s.forward.field, vision::FieldParity::top);
  EXPECT_TRUE(s.forward.interlaced);
  EXPECT_EQ(s.motion.features.sobel_threshold, 160);
  EXPECT_EQ(s.motion.features.min_edge_points, 30);
  EXPECT_DOUBLE_EQ(s.motion.trust.epsilon, 5.0);
  EXPECT_DOUBLE_EQ(s.motion.trust.alpha, 2.0);
  EXPECT_DOUBLE_EQ(s.speed.max_age_s, 1.0);
  EXPECT_DOUBLE_EQ(s.altitude.min_speed_mps, 3.0);
  EXPECT_DOUBLE_EQ(s.speed.window_s, 0.5);
  EXPECT_DOUBLE_EQ(s.control.altitude_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(s.control.skyline_timeout_s, 0.5);
  EXPECT_DOUBLE_EQ(s.control.pitch.target_altitude_m, 30.0);
  EXPECT_TRUE(s.calibration_table_path.empty());
  // finalise() copies the camera keys into the pipeline parameters.
  EXPECT_DOUBLE_EQ(s.altitude.focal_length_px, 800.0);
  EXPECT_TRUE(s.motion.field.interlaced);
  EXPECT_EQ(s.motion.field.field, vision::FieldParity::top);
}

TEST(SettingsDefaults, PrincipalPointIsImageCentre) {
  const Settings s = SettingsLoader().load();
  EXPECT_FALSE(s.down.principal_point_set);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 319.5);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.y, 239.5);
  EXPECT_DOUBLE_EQ(s.forward.principal_point_px.x, 319.5);
  EXPECT_DOUBLE_EQ(s.forward.principal_point_px.y, 239.5);
  EXPECT_DOUBLE_EQ(s.altitude.principal_point_px.x, 319.5);
  EXPECT_DOUBLE_EQ(s.motion.principal_point_px.y, 239.5);
}

TEST(SettingsDefaults, PrincipalPointFollowsChangedWidthAndHeight) {
  SettingsLoader l;
  l.addYaml("down:\n  width: 1280\n  height: 720\nforward:\n  width: 321\n", "flight.yaml");
  const Settings s = l.load();
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 639.5);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.y, 359.5);
  EXPECT_DOUBLE_EQ(s.altitude.principal_point_px.x, 639.5);
  EXPECT_DOUBLE_EQ(s.altitude.principal_point_px.y, 359.5);
  EXPECT_DOUBLE_EQ(s.motion.principal_point_px.x, 639.5);
  EXPECT_DOUBLE_EQ(s.motion.principal_point_px.y, 359.5);
  EXPECT_DOUBLE_EQ(s.forward.principal_point_px.x, 160.0);
  EXPECT_DOUBLE_EQ(s.forward.principal_point_px.y, 239.5);
}

TEST(SettingsDefaults, PrincipalPointFollowsWidthSetOnCommandLine) {
  SettingsLoader l;
  l.addOverride("down.height=101");
  const Settings s = l.load();
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 319.5);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.y, 50.0);
}

TEST(SettingsDefaults, ExplicitPrincipalPointKeptWhenSizeChanges) {
  SettingsLoader l;
  l.addYaml("down:\n  principal_point_px: [300.25, 250.75]\n", "flight.yaml");
  l.addOverride("down.width=1280");
  const Settings s = l.load();
  EXPECT_TRUE(s.down.principal_point_set);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 300.25);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.y, 250.75);
  EXPECT_DOUBLE_EQ(s.altitude.principal_point_px.x, 300.25);
}

// ---------------------------------------------------------------------------------------------
// Precedence

TEST(SettingsPrecedence, LastLayerWinsAndSetWinsOverall) {
  const fs::path dir = scratchDir();
  const std::string flight = writeText(dir / "flight.yaml", "down:\n  focal_length_px: 801\n  width: 700\n");
  const std::string config =
      writeText(dir / "config.yaml", "down:\n  focal_length_px: 802\n  height: 500\ngps:\n  window_s: 0.7\n");
  SettingsLoader l;
  l.addFile(flight);
  l.addFile(config);
  l.addOverride("down.focal_length_px=812");
  const Settings s = l.load();
  EXPECT_DOUBLE_EQ(s.down.focal_length_px, 812.0);  // in all three layers: --set wins
  EXPECT_DOUBLE_EQ(s.altitude.focal_length_px, 812.0);
  EXPECT_EQ(s.down.width, 700);                     // only in flight.yaml
  EXPECT_EQ(s.down.height, 500);                    // only in --config
  EXPECT_DOUBLE_EQ(s.speed.window_s, 0.7);
  EXPECT_TRUE(l.warnings().empty());
}

TEST(SettingsPrecedence, ConfigOverridesFlightYaml) {
  SettingsLoader l;
  l.addYaml("down:\n  field: bottom\n  interlaced: false\n", "flight.yaml");
  l.addYaml("down:\n  field: top\n", "config.yaml");
  const Settings s = l.load();
  EXPECT_EQ(s.down.field, vision::FieldParity::top);
  EXPECT_FALSE(s.down.interlaced);
  EXPECT_FALSE(s.motion.field.interlaced);
}

TEST(SettingsPrecedence, LaterSetOverridesEarlierSet) {
  SettingsLoader l;
  l.addYaml("control:\n  target_altitude_m: 40\n", "flight.yaml");
  l.addYaml("control:\n  target_altitude_m: 50\n", "config.yaml");
  l.addOverride("control.target_altitude_m=60");
  l.addOverride("control.target_altitude_m=70");
  EXPECT_DOUBLE_EQ(l.load().control.pitch.target_altitude_m, 70.0);
}

TEST(SettingsPrecedence, InvalidValueInEarlierLayerIsStillAnError) {
  SettingsLoader l;
  l.addYaml("down:\n  width: abc\n", "flight.yaml");
  l.addOverride("down.width=640");
  const std::string msg = configErrorOf([&] { (void)l.load(); });
  EXPECT_TRUE(contains(msg, "flight.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "down.width")) << msg;
}

TEST(SettingsPrecedence, LoadIsRepeatable) {
  SettingsLoader l;
  l.addYaml("down:\n  bogus: 1\n  sobel_threshold: 100\n", "a.yaml");
  const Settings a = l.load();
  const Settings b = l.load();
  EXPECT_EQ(a.motion.features.sobel_threshold, 100);
  EXPECT_EQ(b.motion.features.sobel_threshold, 100);
  EXPECT_EQ(l.warnings().size(), 1u);  // not accumulated across loads
}

// ---------------------------------------------------------------------------------------------
// Values of every kind are applied

TEST(SettingsValues, EveryTypedKeyIsApplied) {
  SettingsLoader l;
  l.addYaml(R"(
down:
  width: 320
  height: 240
  interlaced: false
  field: bottom
  focal_length_px: 812.5
  principal_point_px: [160, 120]
  block_size: 16
  sobel_threshold: 100
  feature_rule: paper
  min_sobel_threshold: 20
  feature_quantile: 0.5
  min_edge_points: 10
  search_x_px: 20
  search_y_px: 24
  subpixel: false
  subpixel_fit: parabola
  lk_presmooth_sigma: 0
  trust_rule: paper
  epsilon: 6
  alpha: 3
  trust_floor_ratio: 2
  trust_noise_ratio: 3
  trust_second_ratio: 1
  direction_tolerance_deg: 4
  disparity_model: paper
  disparity_quantile: 0.3
  filter: median5
  calibration_table: /tmp/cal.csv
gps:
  speed_source: geodesic
  window_s: 1.5
  accel_noise_mps2: 0.2
  position_sigma_m: 3
  speed_sigma_mps: 0.1
  max_age_s: 2
  min_speed_mps: 4
  host: example.org
  port: 1234
control:
  target_altitude_m: 45
  roll_gain_v_per_deg: 0.1
  pitch_invert: true
  roll_invert: true
failsafe:
  altitude_timeout_s: 0.8
  skyline_timeout_s: 0.9
forward:
  field: bottom
  focal_length_px: 510
)",
            "config.yaml");
  const Settings s = l.load();
  EXPECT_TRUE(l.warnings().empty());
  EXPECT_EQ(s.down.width, 320);
  EXPECT_EQ(s.down.height, 240);
  EXPECT_FALSE(s.down.interlaced);
  EXPECT_EQ(s.down.field, vision::FieldParity::bottom);
  EXPECT_DOUBLE_EQ(s.down.focal_length_px, 812.5);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 160.0);
  EXPECT_EQ(s.motion.features.block_size, 16);
  EXPECT_EQ(s.motion.features.sobel_threshold, 100);
  EXPECT_EQ(s.motion.features.rule, vision::FeatureRule::paper);
  EXPECT_EQ(s.motion.features.min_sobel_threshold, 20);
  EXPECT_DOUBLE_EQ(s.motion.features.adaptive_quantile, 0.5);
  EXPECT_EQ(s.motion.features.min_edge_points, 10);
  EXPECT_EQ(s.motion.search_x_px, 20);
  EXPECT_EQ(s.motion.search_y_px, 24);
  EXPECT_FALSE(s.motion.subpixel);
  EXPECT_EQ(s.motion.subpixel_fit, vision::SubpixelFit::parabola);
  EXPECT_DOUBLE_EQ(s.motion.lk_presmooth_sigma, 0.0);
  EXPECT_EQ(s.motion.trust.rule, vision::TrustRule::paper);
  EXPECT_DOUBLE_EQ(s.motion.trust.epsilon, 6.0);
  EXPECT_DOUBLE_EQ(s.motion.trust.alpha, 3.0);
  EXPECT_DOUBLE_EQ(s.motion.trust.floor_ratio, 2.0);
  EXPECT_DOUBLE_EQ(s.motion.trust.noise_ratio, 3.0);
  EXPECT_DOUBLE_EQ(s.motion.trust.second_ratio, 1.0);
  EXPECT_DOUBLE_EQ(s.motion.direction.tolerance_deg, 4.0);
  EXPECT_EQ(s.altitude.disparity.model, altitude::DisparityModel::paper);
  EXPECT_DOUBLE_EQ(s.altitude.disparity.quantile, 0.3);
  EXPECT_EQ(s.altitude.filter.kind, altitude::FilterKind::median5);
  EXPECT_EQ(s.calibration_table_path, "/tmp/cal.csv");
  EXPECT_EQ(s.speed.source, gps::SpeedSource::geodesic);
  EXPECT_DOUBLE_EQ(s.speed.window_s, 1.5);
  EXPECT_DOUBLE_EQ(s.speed.accel_noise_mps2, 0.2);
  EXPECT_DOUBLE_EQ(s.speed.position_sigma_m, 3.0);
  EXPECT_DOUBLE_EQ(s.speed.speed_sigma_mps, 0.1);
  EXPECT_DOUBLE_EQ(s.speed.max_age_s, 2.0);
  EXPECT_DOUBLE_EQ(s.altitude.min_speed_mps, 4.0);
  EXPECT_EQ(s.gps_host, "example.org");
  EXPECT_EQ(s.gps_port, 1234);
  EXPECT_DOUBLE_EQ(s.control.pitch.target_altitude_m, 45.0);
  EXPECT_DOUBLE_EQ(s.control.roll.gain_v_per_deg, 0.1);
  EXPECT_TRUE(s.control.pitch.invert);
  EXPECT_TRUE(s.control.roll.invert);
  EXPECT_DOUBLE_EQ(s.control.altitude_timeout_s, 0.8);
  EXPECT_DOUBLE_EQ(s.control.skyline_timeout_s, 0.9);
  EXPECT_EQ(s.forward.field, vision::FieldParity::bottom);
  EXPECT_DOUBLE_EQ(s.forward.focal_length_px, 510.0);
  // Camera keys reach the pipeline parameters.
  EXPECT_FALSE(s.motion.field.interlaced);
  EXPECT_EQ(s.motion.field.field, vision::FieldParity::bottom);
  EXPECT_DOUBLE_EQ(s.altitude.focal_length_px, 812.5);
}

TEST(SettingsValues, NestedMapsFlattenToDottedKeys) {
  // Block style, flow style and deeper nesting all give the same dotted keys as --set.
  SettingsLoader a;
  a.addYaml("down: {focal_length_px: 777, field: bottom}\ncapture:\n  down:\n    device: /dev/video1\n", "a.yaml");
  SettingsLoader b;
  b.addOverride("down.focal_length_px=777");
  b.addOverride("down.field=bottom");
  b.addOverride("capture.down.device=/dev/video1");
  const Settings sa = a.load();
  const Settings sb = b.load();
  EXPECT_TRUE(a.warnings().empty());
  EXPECT_TRUE(b.warnings().empty());
  EXPECT_DOUBLE_EQ(sa.down.focal_length_px, 777.0);
  EXPECT_DOUBLE_EQ(sb.down.focal_length_px, 777.0);
  EXPECT_EQ(sa.down.field, vision::FieldParity::bottom);
  EXPECT_EQ(sb.down.field, vision::FieldParity::bottom);
}

TEST(SettingsValues, DeepUnknownKeyIsReportedWithFullDottedPath) {
  SettingsLoader l;
  l.addYaml("capture:\n  down:\n    colour: red\n", "cfg.yaml");
  (void)l.load();
  ASSERT_EQ(l.warnings().size(), 1u);
  EXPECT_TRUE(contains(l.warnings()[0], "capture.down.colour")) << l.warnings()[0];
}

TEST(SettingsValues, SetValueIsParsedAsYaml) {
  SettingsLoader l;
  l.addOverride("down.principal_point_px=[100, 80.5]");
  l.addOverride("down.interlaced=false");
  l.addOverride("gps.host=gps.local");
  const Settings s = l.load();
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.x, 100.0);
  EXPECT_DOUBLE_EQ(s.down.principal_point_px.y, 80.5);
  EXPECT_FALSE(s.down.interlaced);
  EXPECT_EQ(s.gps_host, "gps.local");
}

TEST(SettingsValues, EmptyDocumentIsAccepted) {
  SettingsLoader l;
  l.addYaml("", "empty.yaml");
  l.addYaml("# only a comment\n", "comment.yaml");
  const Settings s = l.load();
  EXPECT_DOUBLE_EQ(s.down.focal_length_px, 800.0);
  EXPECT_TRUE(l.warnings().empty());
}

TEST(SettingsValues, BoundsAreInclusive) {
  SettingsLoader l;
  l.addOverride("down.sobel_threshold=2040");
  l.addOverride("down.min_edge_points=0");
  l.addOverride("gps.port=65535");
  l.addOverride("down.feature_quantile=1");
  const Settings s = l.load();
  EXPECT_EQ(s.motion.features.sobel_threshold, 2040);
  EXPECT_EQ(s.motion.features.min_edge_points, 0);
  EXPECT_EQ(s.gps_port, 65535);
  EXPECT_DOUBLE_EQ(s.motion.features.adaptive_quantile, 1.0);
}

// ---------------------------------------------------------------------------------------------
// Enum keys

struct EnumKey {
  std::string key;
  std::vector<std::string> options;
};

const std::vector<EnumKey>& enumKeys() {
  static const std::vector<EnumKey> keys = {
      {"down.field", {"top", "bottom"}},
      {"forward.field", {"top", "bottom"}},
      {"down.feature_rule", {"adaptive", "paper"}},
      {"down.subpixel_fit", {"equiangular", "parabola", "lucas_kanade"}},
      {"down.trust_rule", {"adaptive", "paper"}},
      {"down.disparity_model", {"plane", "paper"}},
      {"down.filter", {"none", "median5", "kalman"}},
      {"gps.speed_source", {"fused", "geodesic", "receiver"}},
      {"record.codec", {"ffvhuff", "ffv1"}},
      {"capture.down.source", {"v4l2", "file", "none"}},
      {"capture.forward.source", {"v4l2", "file", "none"}},
      {"capture.down.pixel_format", {"YUYV", "GREY"}},
      {"capture.forward.pixel_format", {"YUYV", "GREY"}},
      {"dac.kind", {"comedi", "csv"}},
      {"gps.source", {"gpsd", "nmea_log"}},
  };
  return keys;
}

TEST(SettingsEnums, EveryOptionIsAccepted) {
  for (const auto& k : enumKeys()) {
    for (const auto& option : k.options) {
      SettingsLoader l;
      l.addOverride(k.key + "=" + option);
      EXPECT_NO_THROW((void)l.load()) << k.key << "=" << option;
      EXPECT_TRUE(l.warnings().empty()) << k.key;
    }
  }
}

TEST(SettingsEnums, BadValueNamesKeyAndListsOptions) {
  for (const auto& k : enumKeys()) {
    SCOPED_TRACE(k.key);
    const std::string msg = overrideError(k.key + "=sideways");
    expectOneLine(msg);
    EXPECT_TRUE(contains(msg, "'" + k.key + "'")) << msg;
    EXPECT_TRUE(contains(msg, "--set")) << msg;
    EXPECT_TRUE(contains(msg, "sideways")) << msg;
    for (const auto& option : k.options) EXPECT_TRUE(contains(msg, option)) << msg;
  }
}

TEST(SettingsEnums, BadValueInFileNamesFileAndKey) {
  const std::string msg = loadError("down:\n  filter: kalmann\n", "/cfg/flight.yaml");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "/cfg/flight.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "down.filter")) << msg;
  EXPECT_TRUE(contains(msg, "none|median5|kalman")) << msg;
}

TEST(SettingsEnums, RecordCodecDefaultsToFfvhuffAndRefusesLossyCodecs) {
  EXPECT_EQ(SettingsLoader().load().live.record_codec, capture::VideoCodec::ffvhuff);
  SettingsLoader l;
  l.addOverride("record.codec=ffv1");
  EXPECT_EQ(l.load().live.record_codec, capture::VideoCodec::ffv1);
  const std::string msg = overrideError("record.codec=h264");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "'record.codec'")) << msg;
  EXPECT_TRUE(contains(msg, "ffvhuff|ffv1")) << msg;
}

TEST(SettingsEnums, CaseMattersAndNonScalarsRejected) {
  EXPECT_TRUE(contains(overrideError("down.field=Top"), "top|bottom"));
  EXPECT_TRUE(contains(overrideError("down.field=[top]"), "top|bottom"));
  EXPECT_TRUE(contains(overrideError("gps.speed_source={a: 1}"), "fused|geodesic|receiver"));
}

// ---------------------------------------------------------------------------------------------
// Wrong types and ranges (SPEC section 11: one line naming the file and key)

TEST(SettingsTypes, StringForIntRejectedNamingFileAndKey) {
  const fs::path dir = scratchDir();
  const std::string path = writeText(dir / "config.yaml", "down:\n  width: wide\n");
  SettingsLoader l;
  l.addFile(path);
  const std::string msg = configErrorOf([&] { (void)l.load(); });
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, path)) << msg;
  EXPECT_TRUE(contains(msg, "down.width")) << msg;
  EXPECT_TRUE(contains(msg, "integer")) << msg;
}

TEST(SettingsTypes, FractionForIntRejected) {
  const std::string msg = loadError("down:\n  sobel_threshold: 160.5\n", "c.yaml");
  EXPECT_TRUE(contains(msg, "down.sobel_threshold")) << msg;
  EXPECT_TRUE(contains(msg, "integer")) << msg;
}

TEST(SettingsTypes, ListForNumberRejectedNamingFileAndKey) {
  const std::string msg = loadError("down:\n  focal_length_px: [800, 801]\n", "/data/flight.yaml");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "/data/flight.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "down.focal_length_px")) << msg;
  EXPECT_TRUE(contains(msg, "number")) << msg;
}

TEST(SettingsTypes, StringForNumberRejected) {
  const std::string msg = loadError("gps:\n  max_age_s: soon\n", "c.yaml");
  EXPECT_TRUE(contains(msg, "gps.max_age_s")) << msg;
  EXPECT_TRUE(contains(msg, "number")) << msg;
}

TEST(SettingsTypes, NonFiniteNumberRejected) {
  for (const char* v : {".nan", ".inf", "-.inf"}) {
    const std::string msg = overrideError(std::string("control.target_altitude_m=") + v);
    EXPECT_TRUE(contains(msg, "control.target_altitude_m")) << v << ": " << msg;
  }
}

TEST(SettingsTypes, MapForBoolRejectedViaSet) {
  const std::string msg = overrideError("down.interlaced={yes: 1}");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "--set")) << msg;
  EXPECT_TRUE(contains(msg, "down.interlaced")) << msg;
  EXPECT_TRUE(contains(msg, "true or false")) << msg;
}

// BUG: a map given for a scalar key in a YAML file is flattened into child keys
// ("down.interlaced.a"), which are then reported as unknown-key *warnings*; load() succeeds and
// keeps the default. SPEC section 11 requires a wrong-type error naming the file and key.
TEST(SettingsTypes, MapForBoolInFileRejectedNamingFileAndKey) {
  const std::string msg = loadError("down:\n  interlaced:\n    a: 1\n", "/cfg/config.yaml");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "/cfg/config.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "'down.interlaced'")) << msg;
}

// Same root cause, any scalar key: a map for a number is not a type error either.
TEST(SettingsTypes, MapForNumberInFileRejected) {
  const std::string msg = loadError("down:\n  focal_length_px: {value: 800}\n", "flight.yaml");
  EXPECT_TRUE(contains(msg, "flight.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "'down.focal_length_px'")) << msg;
}

// File values are re-serialised and parsed again in load(): a quoted string must survive the round
// trip (" #..." must not become a comment, "a: b" must not become a map).
TEST(SettingsValues, QuotedStringKeptVerbatim) {
  SettingsLoader l;
  l.addYaml("down:\n  calibration_table: \"/data/flight #3/cal.csv\"\ngps:\n  host: \"a: b\"\n", "c.yaml");
  Settings s;
  ASSERT_NO_THROW(s = l.load());
  EXPECT_EQ(s.calibration_table_path, "/data/flight #3/cal.csv");
  EXPECT_EQ(s.gps_host, "a: b");
}

TEST(SettingsTypes, StringForBoolRejected) {
  const std::string msg = loadError("control:\n  pitch_invert: maybe\n", "c.yaml");
  EXPECT_TRUE(contains(msg, "control.pitch_invert")) << msg;
  EXPECT_TRUE(contains(msg, "true or false")) << msg;
}

TEST(SettingsTypes, ListForStringRejected) {
  const std::string msg = loadError("gps:\n  host: [a, b]\n", "c.yaml");
  EXPECT_TRUE(contains(msg, "gps.host")) << msg;
  EXPECT_TRUE(contains(msg, "string")) << msg;
}

TEST(SettingsTypes, NullValueRejected) {
  const std::string msg = loadError("down:\n  width:\n", "c.yaml");
  EXPECT_TRUE(contains(msg, "c.yaml")) << msg;
  EXPECT_TRUE(contains(msg, "down.width")) << msg;
}

TEST(SettingsTypes, PrincipalPointNeedsTwoNumbers) {
  EXPECT_TRUE(contains(loadError("down:\n  principal_point_px: [1, 2, 3]\n"), "down.principal_point_px"));
  EXPECT_TRUE(contains(loadError("down:\n  principal_point_px: 5\n"), "down.principal_point_px"));
  EXPECT_TRUE(contains(loadError("down:\n  principal_point_px: [a, 2]\n"), "down.principal_point_px"));
}

TEST(SettingsRanges, OutOfRangeRejectedNamingFileAndKey) {
  struct Case {
    const char* yaml;
    const char* key;
  };
  const std::vector<Case> cases = {
      {"down:\n  focal_length_px: 0\n", "down.focal_length_px"},
      {"down:\n  focal_length_px: -800\n", "down.focal_length_px"},
      {"down:\n  width: 8\n", "down.width"},
      {"down:\n  height: 100000\n", "down.height"},
      {"down:\n  sobel_threshold: 0\n", "down.sobel_threshold"},
      {"down:\n  min_edge_points: -1\n", "down.min_edge_points"},
      {"down:\n  epsilon: 256\n", "down.epsilon"},
      {"down:\n  alpha: -0.5\n", "down.alpha"},
      {"down:\n  feature_quantile: 1.5\n", "down.feature_quantile"},
      {"gps:\n  max_age_s: 0\n", "gps.max_age_s"},
      {"gps:\n  window_s: 11\n", "gps.window_s"},
      {"gps:\n  min_speed_mps: -1\n", "gps.min_speed_mps"},
      {"gps:\n  port: 0\n", "gps.port"},
      {"gps:\n  port: 70000\n", "gps.port"},
      {"control:\n  target_altitude_m: 0.5\n", "control.target_altitude_m"},
      {"failsafe:\n  altitude_timeout_s: 0\n", "failsafe.altitude_timeout_s"},
      {"failsafe:\n  skyline_timeout_s: 61\n", "failsafe.skyline_timeout_s"},
      {"dac:\n  pitch_channel: 256\n", "dac.pitch_channel"},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.yaml);
    const std::string msg = loadError(c.yaml, "/etc/monoalt/monoalt.yaml");
    expectOneLine(msg);
    EXPECT_TRUE(contains(msg, "/etc/monoalt/monoalt.yaml")) << msg;
    EXPECT_TRUE(contains(msg, std::string("'") + c.key + "'")) << msg;
    EXPECT_TRUE(contains(msg, "must be")) << msg;
  }
}

TEST(SettingsRanges, HugeIntegerRejectedNotWrapped) {
  const std::string msg = overrideError("down.width=99999999999999999999");
  EXPECT_TRUE(contains(msg, "down.width")) << msg;
  const std::string msg2 = overrideError("down.width=4294967936");  // 2^32 + 640
  EXPECT_TRUE(contains(msg2, "down.width")) << msg2;
}

// ---------------------------------------------------------------------------------------------
// YAML syntax, files, --set syntax

TEST(SettingsSyntax, YamlErrorNamesFileAndLine) {
  const std::string text = "down:\n  width: 640\n  height: [480, 1\n  field: top\n";
  const std::string msg = configErrorOf([&] {
    SettingsLoader l;
    l.addYaml(text, "/flights/a/flight.yaml");
  });
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "/flights/a/flight.yaml:")) << msg;
  EXPECT_TRUE(contains(msg, "YAML")) << msg;
}

TEST(SettingsSyntax, YamlErrorLineNumberIsOneBased) {
  // Line 3 has the error (a second value on a key); lines 1-2 are fine.
  const std::string text = "down:\n  width: 640\n  height: 480: 3\n";
  const std::string msg = configErrorOf([&] {
    SettingsLoader l;
    l.addYaml(text, "f.yaml");
  });
  EXPECT_TRUE(contains(msg, "f.yaml:3:")) << msg;
}

TEST(SettingsSyntax, YamlErrorInFileNamesPathAndLine) {
  const fs::path dir = scratchDir();
  const std::string path = writeText(dir / "bad.yaml", "gps:\n  host: x\n  port: 1\n\tbad: tab\n");
  const std::string msg = configErrorOf([&] {
    SettingsLoader l;
    l.addFile(path);
  });
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, path + ":4:")) << msg;
}

// Found by tests/fuzz/fuzz_settings: a key that is a mapping escaped as yaml-cpp's "bad conversion",
// naming neither the file nor the key, and the command exited 1 instead of 2.
TEST(SettingsSyntax, KeyThatIsNotANameNamesFileLineAndParent) {
  const std::string msg = configErrorOf([] {
    SettingsLoader l;
    l.addYaml("down:\n  width: 640\n  ? {b: c}\n  : 1\n", "keys.yaml");
  });
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "keys.yaml:3:")) << msg;
  EXPECT_TRUE(contains(msg, "'down'")) << msg;
  const std::string top = configErrorOf([] {
    SettingsLoader l;
    l.addYaml("{[a]: 1}\n", "top.yaml");
  });
  EXPECT_TRUE(contains(top, "top.yaml:1:")) << top;
}

TEST(SettingsSyntax, TopLevelMustBeAMap) {
  const std::string msg = configErrorOf([] {
    SettingsLoader l;
    l.addYaml("- a\n- b\n", "list.yaml");
  });
  EXPECT_TRUE(contains(msg, "list.yaml")) << msg;
}

TEST(SettingsSyntax, MissingFileNamesPath) {
  const std::string path = (scratchDir() / "nope.yaml").string();
  const std::string msg = configErrorOf([&] {
    SettingsLoader l;
    l.addFile(path);
  });
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, path)) << msg;
}

TEST(SettingsSyntax, MissingCalibrationTableNamesPathAndKey) {
  Settings s;
  s.calibration_table_path = (scratchDir() / "nope.csv").string();
  const std::string msg = configErrorOf([&] { (void)loadCalibrationTable(s); });
  EXPECT_EQ(msg, s.calibration_table_path + ": cannot read calibration table (down.calibration_table)");
}

TEST(SettingsSyntax, SetWithoutEqualsRejected) {
  for (const char* bad : {"down.focal_length_px", "down.focal_length_px:812", "", "=812"}) {
    SCOPED_TRACE(bad);
    const std::string msg = configErrorOf([&] {
      SettingsLoader l;
      l.addOverride(bad);
    });
    expectOneLine(msg);
    EXPECT_TRUE(contains(msg, "--set")) << msg;
    EXPECT_TRUE(contains(msg, "KEY=VALUE")) << msg;
  }
}

TEST(SettingsSyntax, SetValueMayContainEquals) {
  SettingsLoader l;
  l.addOverride("gps.host=a=b");
  EXPECT_EQ(l.load().gps_host, "a=b");
}

TEST(SettingsSyntax, SetWithBadYamlValueNamesKey) {
  const std::string msg = overrideError("down.principal_point_px=[1, 2");
  expectOneLine(msg);
  EXPECT_TRUE(contains(msg, "--set")) << msg;
  EXPECT_TRUE(contains(msg, "down.principal_point_px")) << msg;
}

// ---------------------------------------------------------------------------------------------
// Unknown keys

TEST(SettingsUnknown, UnknownKeyIsAWarningNamingKeyAndSource) {
  SettingsLoader l;
  l.addYaml("down:\n  focal_lenght_px: 812\n  width: 700\n", "/b/flight.yaml");
  Settings s;
  ASSERT_NO_THROW(s = l.load());
  EXPECT_EQ(s.down.width, 700);
  EXPECT_DOUBLE_EQ(s.down.focal_length_px, 800.0);  // the misspelt key has no effect
  ASSERT_EQ(l.warnings().size(), 1u);
  const std::string& w = l.warnings()[0];
  expectOneLine(w);
  EXPECT_TRUE(contains(w, "down.focal_lenght_px")) << w;
  EXPECT_TRUE(contains(w, "/b/flight.yaml")) << w;
}

// A key typed on the command line is meant to act: misspelt, it is an error, not a silent default.
TEST(SettingsUnknown, UnknownSetKeyIsAnErrorNamingSetAndKey) {
  SettingsLoader l;
  l.addOverride("down.zoom=2");
  try {
    (void)l.load();
    FAIL() << "no error for an unknown --set key";
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    expectOneLine(msg);
    EXPECT_TRUE(contains(msg, "'down.zoom'")) << msg;
    EXPECT_TRUE(contains(msg, "--set")) << msg;
  }
}

TEST(SettingsUnknown, UnknownTopLevelSectionWarnsPerKey) {
  SettingsLoader l;
  l.addYaml("camera:\n  a: 1\n  b: 2\n", "x.yaml");
  (void)l.load();
  ASSERT_EQ(l.warnings().size(), 2u);
  EXPECT_TRUE(contains(l.warnings()[0], "camera.a"));
  EXPECT_TRUE(contains(l.warnings()[1], "camera.b"));
}

TEST(SettingsUnknown, LiveDaemonKeysAreKnown) {
  SettingsLoader l;
  l.addYaml(R"(
capture:
  down: {source: v4l2, device: /dev/video0, pixel_format: GREY, input: 1}
  forward: {source: file, video: f.mkv, frames_csv: f.csv, input: 0}
dac:
  kind: comedi
  device: /dev/comedi0
  pitch_channel: 0
  roll_channel: 1
control:
  socket: /run/monoalt.sock
)",
            "live.yaml");
  Settings s;
  ASSERT_NO_THROW(s = l.load());
  EXPECT_TRUE(l.warnings().empty()) << l.warnings().front();
  EXPECT_EQ(s.live.down.source, capture::SourceKind::v4l2);
  EXPECT_EQ(s.live.down.pixel_format, capture::PixelFormat::grey);
  EXPECT_EQ(s.live.down.input, 1);
  EXPECT_EQ(s.live.forward.source, capture::SourceKind::file);
  EXPECT_EQ(s.live.forward.pixel_format, capture::PixelFormat::yuyv);
  EXPECT_EQ(s.live.forward.video, "f.mkv");
}

TEST(SettingsLive, CaptureDefaultsAreBothCardsInYuyv) {
  const Settings s = SettingsLoader().load();
  for (const auto* stream : {&s.live.down, &s.live.forward}) {
    EXPECT_EQ(stream->source, capture::SourceKind::v4l2);
    EXPECT_EQ(stream->pixel_format, capture::PixelFormat::yuyv);
    EXPECT_EQ(stream->input, 0);
  }
  EXPECT_EQ(s.live.down.device, "/dev/video0");
  EXPECT_EQ(s.live.forward.device, "/dev/video1");
}

TEST(SettingsLive, DacConfigTakesTheDacKeysAndTheModeInputLine) {
  const dac::DacConfig defaults = dacConfig(SettingsLoader().load());
  EXPECT_EQ(defaults.kind, dac::DacKind::comedi);
  EXPECT_EQ(defaults.device, "/dev/comedi0");
  EXPECT_EQ(defaults.pitch_channel, 0);
  EXPECT_EQ(defaults.roll_channel, 1);
  EXPECT_EQ(defaults.mode_input_channel, -1);
  EXPECT_FALSE(defaults.hasModeInput());
  SettingsLoader l;
  l.addOverride("dac.kind=csv");
  l.addOverride("dac.csv_path=/tmp/dac.csv");
  l.addOverride("dac.device=/dev/comedi3");
  l.addOverride("dac.pitch_channel=4");
  l.addOverride("dac.roll_channel=5");
  l.addOverride("control.mode_input_channel=2");
  const dac::DacConfig c = dacConfig(l.load());
  EXPECT_EQ(c.kind, dac::DacKind::csv);
  EXPECT_EQ(c.csv_path, "/tmp/dac.csv");
  EXPECT_EQ(c.device, "/dev/comedi3");
  EXPECT_EQ(c.pitch_channel, 4);
  EXPECT_EQ(c.roll_channel, 5);
  EXPECT_EQ(c.mode_input_channel, 2);
  EXPECT_FALSE(c.hasModeInput());  // a CSV D/A has no switch line
}

TEST(SettingsLive, GpsConfigIsGpsdByDefaultOrTheNmeaLog) {
  const gpsd::GpsConfig defaults = gpsConfig(SettingsLoader().load());
  EXPECT_EQ(defaults.kind, gpsd::GpsSourceKind::gpsd);
  EXPECT_EQ(defaults.host, "localhost");
  EXPECT_EQ(defaults.port, 2947);
  EXPECT_EQ(defaults.reconnect_s, 0.5);
  EXPECT_EQ(defaults.nmea_log, "");
  SettingsLoader l;
  l.addYaml("gps:\n  source: nmea_log\n  nmea_log: /b/gps.nmea\n  port: 3000\n", "gps.yaml");
  const gpsd::GpsConfig c = gpsConfig(l.load());
  EXPECT_TRUE(l.warnings().empty());
  EXPECT_EQ(c.kind, gpsd::GpsSourceKind::nmea_log);
  EXPECT_EQ(c.nmea_log, "/b/gps.nmea");
  EXPECT_EQ(c.port, 3000);
  EXPECT_TRUE(contains(overrideError("gps.nmea_log=[a, b]"), "'gps.nmea_log': expected a string"));
}

TEST(SettingsLive, CaptureConfigTakesTheStreamsKeysAndTheCamerasSize) {
  SettingsLoader l;
  l.addOverride("capture.forward.source=file");
  l.addOverride("capture.forward.video=/b/forward.mkv");
  l.addOverride("capture.forward.frames_csv=/b/forward.csv");
  l.addOverride("capture.down.device=/dev/video4");
  l.addOverride("capture.down.input=2");
  l.addOverride("capture.down.pixel_format=GREY");
  l.addOverride("down.width=720");
  l.addOverride("down.height=576");
  const Settings s = l.load();
  const capture::CaptureConfig down = captureConfig(s.live.down, s.down);
  EXPECT_EQ(down.kind, capture::SourceKind::v4l2);
  EXPECT_EQ(down.device, "/dev/video4");
  EXPECT_EQ(down.input, 2);
  EXPECT_EQ(down.pixel_format, capture::PixelFormat::grey);
  EXPECT_EQ(down.width, 720);
  EXPECT_EQ(down.height, 576);
  const capture::CaptureConfig forward = captureConfig(s.live.forward, s.forward);
  EXPECT_EQ(forward.kind, capture::SourceKind::file);
  EXPECT_EQ(forward.video, "/b/forward.mkv");
  EXPECT_EQ(forward.frames_csv, "/b/forward.csv");
  EXPECT_EQ(forward.width, 640);
  EXPECT_EQ(forward.height, 480);
}

// ---------------------------------------------------------------------------------------------
// knownKeys()

TEST(SettingsKnownKeys, EveryKeyOnceWithDoc) {
  const std::vector<std::string> keys = knownKeys();
  ASSERT_FALSE(keys.empty());
  std::set<std::string> seen;
  for (const std::string& entry : keys) {
    const auto colon = entry.find(": ");
    ASSERT_NE(colon, std::string::npos) << entry;
    const std::string key = entry.substr(0, colon);
    const std::string doc = entry.substr(colon + 2);
    EXPECT_FALSE(key.empty()) << entry;
    EXPECT_EQ(key.find(' '), std::string::npos) << entry;
    EXPECT_GE(doc.size(), 5u) << "no doc string for " << key;
    EXPECT_EQ(entry.find('\n'), std::string::npos) << entry;
    EXPECT_TRUE(seen.insert(key).second) << "listed twice: " << key;
  }
}

TEST(SettingsKnownKeys, ContainsTheSpecAndEnumKeys) {
  std::set<std::string> listed;
  for (const std::string& entry : knownKeys()) listed.insert(entry.substr(0, entry.find(": ")));
  for (const char* key :
       {"down.width", "down.height", "down.interlaced", "down.field", "down.focal_length_px",
        "down.principal_point_px", "forward.width", "forward.height", "forward.interlaced", "forward.field",
        "forward.focal_length_px", "forward.principal_point_px", "down.sobel_threshold", "down.min_edge_points",
        "down.epsilon", "down.alpha", "gps.max_age_s", "gps.min_speed_mps", "gps.window_s",
        "failsafe.altitude_timeout_s", "failsafe.skyline_timeout_s", "control.target_altitude_m"}) {
    EXPECT_EQ(listed.count(key), 1u) << key;
  }
  for (const auto& k : enumKeys()) EXPECT_EQ(listed.count(k.key), 1u) << k.key;
}

TEST(SettingsKnownKeys, EveryListedKeyIsAcceptedWithoutWarning) {
  // Each listed key loads (with some value of its type) and never produces an unknown-key warning.
  for (const std::string& entry : knownKeys()) {
    const std::string key = entry.substr(0, entry.find(": "));
    SettingsLoader l;
    l.addOverride(key + "=1");
    try {
      (void)l.load();
    } catch (const ConfigError& e) {
      // Wrong type for this key is fine here; the error must name it.
      EXPECT_TRUE(contains(e.what(), "'" + key + "'")) << e.what();
    }
    EXPECT_TRUE(l.warnings().empty()) << key;
  }
}

}  // namespace
}  // namespace monoalt::runtime

// ---------------------------------------------------------------------------------------------
// The lens model of monoalt calibrate (SPEC section 6)

namespace monoalt::runtime {
namespace {

TEST(SettingsLens, NoneByDefaultAndZerosAreNone) {
  EXPECT_FALSE(SettingsLoader().load().motion.lens.distorted());
  SettingsLoader l;
  l.addOverride("down.dist_coeffs=[0, 0, 0, 0, 0]");
  EXPECT_FALSE(l.load().motion.lens.distorted());
}

TEST(SettingsLens, MatrixAndCoefficientsReachThePipeline) {
  SettingsLoader l;
  l.addYaml("down.camera_matrix: [812, 0, 322.5, 0, 810, 236.25, 0, 0, 1]\ndown.dist_coeffs: [-0.2, 0.05, 0.001, "
            "-0.002]\ndown.focal_length_px: 811\n",
            "lens.yaml");
  const Settings s = l.load();
  EXPECT_TRUE(l.warnings().empty());
  const vision::LensModel& lens = s.motion.lens;
  EXPECT_TRUE(lens.distorted());
  EXPECT_EQ(lens.fx_px, 812.0);
  EXPECT_EQ(lens.fy_px, 810.0);
  EXPECT_EQ(lens.cx_px, 322.5);
  EXPECT_EQ(lens.cy_px, 236.25);
  EXPECT_EQ(lens.dist[1], 0.05);
  EXPECT_EQ(lens.dist[3], -0.002);
  EXPECT_EQ(lens.dist[4], 0.0);
  // The matrix's principal point is the pipeline's unless principal_point_px says otherwise.
  EXPECT_EQ(s.motion.principal_point_px, cv::Point2d(322.5, 236.25));
  EXPECT_EQ(s.altitude.principal_point_px, cv::Point2d(322.5, 236.25));
}

TEST(SettingsLens, CoefficientsWithoutMatrixUseTheCameraKeys) {
  SettingsLoader l;
  l.addYaml("down:\n  focal_length_px: 650\n  dist_coeffs: [-0.1, 0, 0, 0, 0.01]\n", "lens.yaml");
  const vision::LensModel lens = l.load().motion.lens;
  EXPECT_EQ(lens.fx_px, 650.0);
  EXPECT_EQ(lens.fy_px, 650.0);
  EXPECT_EQ(lens.cx_px, 319.5);
  EXPECT_EQ(lens.dist[4], 0.01);
}

TEST(SettingsLens, FocalLengthFarFromTheMatrixIsAWarning) {
  SettingsLoader l;
  l.addYaml("down.camera_matrix: [812, 0, 320, 0, 810, 240, 0, 0, 1]\n", "lens.yaml");
  (void)l.load();
  ASSERT_EQ(l.warnings().size(), 1U);
  EXPECT_TRUE(contains(l.warnings()[0], "down.focal_length_px 800 differs from down.camera_matrix's 811"))
      << l.warnings()[0];
}

TEST(SettingsLens, MalformedValuesNameTheKey) {
  for (const std::string bad : {"down.camera_matrix: [800, 0, 320, 0, 800, 240]",
                                "down.camera_matrix: [800, 1, 320, 0, 800, 240, 0, 0, 1]",
                                "down.camera_matrix: [800, 0, 320, 0, 800, 240, 0, 0, 2]"}) {
    const std::string msg = loadError(bad + "\n");
    expectOneLine(msg);
    EXPECT_TRUE(contains(msg, "test.yaml: key 'down.camera_matrix': expected [] or [fx, 0, cx, 0, fy, cy, 0, 0, 1]"))
        << msg;
  }
  EXPECT_TRUE(contains(loadError("down.camera_matrix: [-800, 0, 320, 0, 800, 240, 0, 0, 1]\n"), "must be positive"));
  const std::string msg = loadError("down.dist_coeffs: [0.1, 0.2, 0.3]\n");
  EXPECT_TRUE(contains(msg, "key 'down.dist_coeffs': expected [], [k1, k2, p1, p2] or [k1, k2, p1, p2, k3]")) << msg;
  EXPECT_TRUE(contains(loadError("down.dist_coeffs: [a, 0, 0, 0]\n"), "expected a number"));
}

}  // namespace
}  // namespace monoalt::runtime
