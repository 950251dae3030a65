// End to end: `monoalt simulate` over real aerial photographs, then `monoalt replay`, checked
// against the simulator's truth with the accuracy bounds of SPEC section 10.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "support/process.hpp"
#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/control/laws.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

struct Scenario {
  const char* name;
  const char* texture;
  double altitude_m;
  double speed_mps;
  double crab_deg;
  double heading_deg;
  const char* terrain;
  const char* extra = "";  ///< extra simulate options: another camera, a manoeuvre
  double duration_s = 2.0;
  double max_speed_median_pct = 100.0;  ///< a bound of its own on the fused speed's median error
};

std::ostream& operator<<(std::ostream& os, const Scenario& s) { return os << s.name; }

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * double(v.size() - 1);
  const auto i = static_cast<std::size_t>(pos);
  const std::size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - double(i)) * (v[j] - v[i]);
}

double angleDiff(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

class EndToEnd : public ::testing::TestWithParam<Scenario> {};

/// Errors of one replay against the truth, over its valid pairs.
struct ReplayErrors {
  std::vector<double> alt, dir, speed;  // %, deg, %
  std::size_t pairs = 0;
  std::size_t valid = 0;
};

ReplayErrors replayErrors(const std::string& out_dir, const std::string& bundle) {
  auto alt = readCsvColumns(out_dir + "/altitude.csv");
  auto truth = readCsvColumns(bundle + "/truth.csv");
  ReplayErrors e;
  EXPECT_EQ(alt["frame"].size(), truth["frame"].size());
  const std::size_t n = std::min(alt["frame"].size(), truth["frame"].size());
  e.pairs = n > 0 ? n - 1 : 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (alt["valid"][i] != 1.0) continue;
    ++e.valid;
    const double h = truth["altitude_true_m"][i];
    e.alt.push_back(100.0 * std::abs(alt["altitude_raw_m"][i] - h) / h);
    e.dir.push_back(angleDiff(alt["direction_deg"][i], truth["direction_true_deg"][i]));
    const double v = truth["speed_true_mps"][i];
    e.speed.push_back(100.0 * std::abs(alt["speed_mps"][i] - v) / v);
  }
  return e;
}

TEST_P(EndToEnd, ReplayMeetsTheAccuracyOfSpecSection10) {
  const Scenario& s = GetParam();
  const std::string dir = scratchDir(std::string("e2e_") + s.name);
  const std::string bundle = dir + "/flight";
  char args[1024];
  std::snprintf(args, sizeof args,
                "simulate --quiet --texture '%s' --out '%s' --altitude %g --speed %g --crab %g --heading %g "
                "--terrain %s --duration %g --seed 7 %s",
                dataPath(std::string("textures/") + s.texture).c_str(), bundle.c_str(), s.altitude_m, s.speed_mps,
                s.crab_deg, s.heading_deg, s.terrain, s.duration_s, s.extra);
  const CommandResult sim = runMonoalt(args);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const CommandResult rep = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(rep.exit_code, 0) << rep.output;

  const ReplayErrors e = replayErrors(dir + "/out", bundle);
  ASSERT_GE(e.pairs, 49U);
  const double valid_fraction = double(e.valid) / double(e.pairs);
  ASSERT_FALSE(e.alt.empty()) << rep.output;
  const double alt_med = quantile(e.alt, 0.5), alt_p95 = quantile(e.alt, 0.95);
  const double dir_med = quantile(e.dir, 0.5), speed_med = quantile(e.speed, 0.5);
  // One line per scenario, quoted in the closing note's table.
  std::printf("[accuracy] %-16s valid %5.1f %%  alt err median %.3f %% p95 %.3f %%  speed err median %.3f %%  "
              "direction err median %.3f deg\n",
              s.name, 100.0 * valid_fraction, alt_med, alt_p95, speed_med, dir_med);
  // The same flight with the other two speed sources (SPEC section 5), side by side.
  char line[512];
  std::snprintf(line, sizeof line, "[sources] %-20s speed, altitude err median/p95 %%:  fused %.3f/%.3f %.3f/%.3f", s.name,
                speed_med, quantile(e.speed, 0.95), alt_med, alt_p95);
  std::string sources = line;
  for (const char* source : {"receiver", "geodesic"}) {
    const std::string out = dir + "/out_" + source;
    const CommandResult other =
        runMonoalt("replay --quiet '" + bundle + "' --out '" + out + "' --set gps.speed_source=" + source);
    ASSERT_EQ(other.exit_code, 0) << other.output;
    const ReplayErrors o = replayErrors(out, bundle);
    ASSERT_FALSE(o.alt.empty()) << other.output;
    char buf[160];
    std::snprintf(buf, sizeof buf, " | %s %.3f/%.3f %.3f/%.3f", source, quantile(o.speed, 0.5), quantile(o.speed, 0.95),
                  quantile(o.alt, 0.5), quantile(o.alt, 0.95));
    sources += buf;
  }
  std::printf("%s\n", sources.c_str());
  EXPECT_LE(speed_med, s.max_speed_median_pct);
  EXPECT_GE(valid_fraction, 0.95);
  EXPECT_LE(dir_med, 0.5);
  EXPECT_LE(alt_med, 0.5);
  EXPECT_LE(alt_p95, 1.5);
}

// Flat ground at 15, 30 and 60 m, crab angles both ways, 8-15 m/s, hills; all three photographs.
// Headings keep the island-town flights over land (the sea around it has no texture to match).
INSTANTIATE_TEST_SUITE_P(
    Flights, EndToEnd,
    ::testing::Values(Scenario{"flat15_roads", "aerial_construction_roads_1.jpg", 15, 12, 0, 0, "flat"},
                      Scenario{"flat30_farm", "aerial_farm_road_nir_1.jpg", 30, 10, 0, 0, "flat"},
                      Scenario{"flat60_town", "aerial_island_town_1.jpg", 60, 15, 0, 270, "flat"},
                      Scenario{"crab25_roads", "aerial_construction_roads_1.jpg", 30, 10, 25, 0, "flat"},
                      Scenario{"crab_m20_town", "aerial_island_town_1.jpg", 45, 8, -20, 270, "flat"},
                      Scenario{"hills30_farm", "aerial_farm_road_nir_1.jpg", 30, 12, -15, 0, "hills"},
                      Scenario{"steep_hills25_roads", "aerial_construction_roads_1.jpg", 25, 10, 0, 0, "hills",
                               "--hill-amplitude 8 --hill-wavelength 60"},
                      // Another camera, known to replay only through the bundle's flight.yaml.
                      Scenario{"progressive_f650", "aerial_island_town_1.jpg", 25, 9, 8, 270, "flat",
                               "--progressive --focal 650"},
                      // Issue 14's manoeuvres: 8 -> 15 m/s over 4 s (2.7 m/s2 at the peak), back
                      // down, and a flat turn at 10 degrees per second.
                      Scenario{"accel8_15_roads", "aerial_construction_roads_1.jpg", 30, 8, 0, 0, "flat",
                               "--speed-end 15 --speed-wobble 0", 4.0, 0.3},
                      Scenario{"decel15_8_farm", "aerial_farm_road_nir_1.jpg", 30, 15, 0, 0, "flat",
                               "--speed-end 8 --speed-wobble 0", 4.0, 0.3},
                      Scenario{"turn10_roads", "aerial_construction_roads_1.jpg", 30, 12, 0, 0, "flat",
                               "--turn-rate 10", 3.0}),
    [](const ::testing::TestParamInfo<Scenario>& p) { return std::string(p.param.name); });

TEST(Replay, UsesTheVideosSizeWhenTheCameraKeysDisagree) {
  // An 800x600 progressive camera, its flight.yaml lost: the operator gives the focal length and
  // the scan, and the principal point must follow the video's own size.
  const std::string dir = scratchDir("replay_other_size");
  const std::string bundle = dir + "/flight";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") + "' --out '" +
                       bundle + "' --duration 1 --width 800 --height 600 --progressive --focal 700 --altitude 35")
                .exit_code,
            0);
  std::filesystem::remove(bundle + "/flight.yaml");
  const CommandResult r = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir +
                                     "/out' --set down.interlaced=false --set down.focal_length_px=700");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("video is 800x600"), std::string::npos) << r.output;
  auto alt = readCsvColumns(dir + "/out/altitude.csv");
  auto truth = readCsvColumns(bundle + "/truth.csv");
  std::vector<double> err;
  for (std::size_t i = 1; i < alt["valid"].size(); ++i) {
    if (alt["valid"][i] == 1.0) {
      err.push_back(100.0 * std::abs(alt["altitude_raw_m"][i] / truth["altitude_true_m"][i] - 1.0));
    }
  }
  ASSERT_GE(err.size(), 27U);
  EXPECT_LE(quantile(err, 0.5), 0.5);
}

TEST(Replay, IsByteIdenticalRunToRun) {
  const std::string dir = scratchDir("replay_determinism");
  const std::string bundle = dir + "/flight";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") + "' --out '" +
                       bundle + "' --duration 0.6 --crab 10")
                .exit_code,
            0);
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/a'").exit_code, 0);
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/b'").exit_code, 0);
  for (const char* f : {"altitude.csv", "control.csv", "report.html"}) {
    const std::string a = readFile(dir + "/a/" + f);
    EXPECT_FALSE(a.empty());
    EXPECT_EQ(a, readFile(dir + "/b/" + f)) << f;
  }
  // The bundle's camera keys are honoured and --set wins over them: a 10% longer focal length
  // gives a 10% higher altitude on every valid frame.
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/c' --set down.focal_length_px=880")
                .exit_code,
            0);
  auto base = readCsvColumns(dir + "/a/altitude.csv");
  auto longer = readCsvColumns(dir + "/c/altitude.csv");
  int compared = 0;
  for (std::size_t i = 0; i < base["valid"].size(); ++i) {
    if (base["valid"][i] != 1.0) continue;
    EXPECT_NEAR(longer["altitude_raw_m"][i] / base["altitude_raw_m"][i], 1.1, 1e-3);
    ++compared;
  }
  EXPECT_GT(compared, 10);

  // control.csv follows Table 1 on the altitude that replay reports, row for row.
  auto ctl = readCsvColumns(dir + "/a/control.csv");
  ASSERT_EQ(ctl["pitch_v"].size(), base["valid"].size());
  int checked = 0;
  for (std::size_t i = 0; i < ctl["pitch_v"].size(); ++i) {
    const double dh = ctl["delta_h_m"][i];
    if (!std::isfinite(dh)) {
      EXPECT_EQ(ctl["pitch_v"][i], 2.5);
      continue;
    }
    // delta_h_m is printed to 1 mm: skip rows within that of a Table 1 step.
    if (std::abs(dh / 2.0 - std::round(dh / 2.0)) < 0.001) continue;
    EXPECT_NEAR(ctl["pitch_v"][i], control::pitchVoltage(30.0 - dh, {}), 5e-5) << "row " << i;
    EXPECT_NEAR(dh, 30.0 - base["altitude_m"][i], 1.5e-3) << "row " << i;
    ++checked;
  }
  EXPECT_GT(checked, 10);

  // A calibration table maps every raw altitude through its nearest-baseline row set.
  const std::string table_path = dataPath("calibration/example_calibration.csv");
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/d' --set down.calibration_table='" +
                       table_path + "'")
                .exit_code,
            0);
  const auto table = altitude::CalibrationTable::parseCsv(readFile(table_path), table_path);
  auto calibrated = readCsvColumns(dir + "/d/altitude.csv");
  for (std::size_t i = 0; i < base["valid"].size(); ++i) {
    if (base["valid"][i] != 1.0) continue;
    EXPECT_NEAR(calibrated["altitude_raw_m"][i], table.apply(base["baseline_m"][i], base["altitude_raw_m"][i]), 2e-3);
  }
}

}  // namespace
}  // namespace monoalt::test
