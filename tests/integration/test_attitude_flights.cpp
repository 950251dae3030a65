// Attitude compensation end to end (issues 6 and 13): simulated flights with a gentle attitude
// motion (roll +-3, pitch +-1.7, yaw +-0.9 degrees) seen by both cameras, replayed with
// compensation on and off in one run, against the simulator's truth. The forward view is a known
// horizon line, or a landscape photograph whose skyline is no straight horizon (a mountain
// ridge) or hardly visible (a hazy oblique city): there the visual gyro carries the rotation. The
// yaw is measured twice, by the downward vectors and by the forward gyro, and fused.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <string>
#include <vector>

#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

double quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : v[static_cast<std::size_t>(q * double(v.size() - 1) + 0.5)];
}

double angleDiff(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180.0 ? 360.0 - d : d;
}

struct Figures {
  double valid = 0, alt_med = 0, alt_p95 = 0, dir_med = 0;
};

Figures figures(const std::string& out, const std::string& bundle) {
  auto alt = readCsvColumns(out + "/altitude.csv");
  auto truth = readCsvColumns(bundle + "/truth.csv");
  std::vector<double> alt_err, dir_err;
  const std::size_t n = alt["frame"].size();
  for (std::size_t i = 1; i < n; ++i) {
    if (alt["valid"][i] != 1.0) continue;
    alt_err.push_back(100.0 * std::abs(alt["altitude_raw_m"][i] / truth["altitude_true_m"][i] - 1.0));
    dir_err.push_back(angleDiff(alt["direction_deg"][i], truth["direction_true_deg"][i]));
  }
  return {100.0 * double(alt_err.size()) / double(n - 1), quantile(alt_err, 0.5), quantile(alt_err, 0.95),
          quantile(dir_err, 0.5)};
}

/// altitude.csv's yaw_source column: how many pairs (frame 0 has none) say each way.
std::map<std::string, int> yawSources(const std::string& out) {
  std::map<std::string, int> n;
  const std::vector<std::string> lines = splitLines(readFile(out + "/altitude.csv"));
  if (lines.size() < 2) return n;
  const auto last = [](const std::string& line) { return line.substr(line.rfind(',') + 1); };
  const auto commas = [](const std::string& line) { return std::count(line.begin(), line.end(), ','); };
  EXPECT_EQ(last(lines[0]), "yaw_source");
  for (std::size_t i = 2; i < lines.size(); ++i) {  // after the header and frame 0
    if (commas(lines[i]) == commas(lines[0])) ++n[last(lines[i])];
  }
  return n;
}

struct Flight {
  const char* name;
  const char* terrain;
  const char* texture;
  double altitude_m;
  const char* horizon = "horizon_sea_island_1.jpg";
  const char* scene = "line";
};

class AttitudeFlights : public ::testing::TestWithParam<Flight> {};

TEST_P(AttitudeFlights, CompensationMeetsTheIssueBounds) {
  const Flight& f = GetParam();
  const std::string dir = scratchDir(std::string("attitude_") + f.name);
  const std::string bundle = dir + "/flight";
  char args[1024];
  std::snprintf(args, sizeof args,
                "simulate --quiet --texture '%s' --horizon '%s' --forward-scene %s --out '%s' --duration 4 "
                "--terrain %s --altitude %g --speed 10 --roll-amplitude 2.5 --roll-period 6 --pitch-amplitude 1.4 "
                "--pitch-period 8 --yaw-amplitude 0.75 --yaw-period 10 --seed 11",
                dataPath(std::string("textures/") + f.texture).c_str(),
                dataPath(std::string("horizon/") + f.horizon).c_str(), f.scene, bundle.c_str(), f.terrain,
                f.altitude_m);
  ASSERT_EQ(runMonoalt(args).exit_code, 0);
  for (const char* mode : {"skyline", "off"}) {
    const CommandResult r = runMonoalt("replay --quiet --no-plot '" + bundle + "' --out '" + dir + "/" + mode +
                                       "' --set down.attitude_compensation=" + mode);
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  // The yaw from the downward vectors alone, without the forward gyro's.
  const CommandResult vectors_only = runMonoalt("replay --quiet --no-plot --no-report '" + bundle + "' --out '" + dir +
                                                "/vectors_yaw' --set down.gyro_yaw_sigma_deg=0");
  ASSERT_EQ(vectors_only.exit_code, 0) << vectors_only.output;
  const Figures on = figures(dir + "/skyline", bundle), off = figures(dir + "/off", bundle);
  // One line per flight and mode, quoted in the closing note's tables.
  for (const auto& [mode, fig] : {std::pair{"skyline", on}, std::pair{"off", off}}) {
    std::printf("[attitude] %-12s %-8s valid %5.1f %%  alt err median %.3f %% p95 %.3f %%  direction err median "
                "%.3f deg\n",
                f.name, mode, fig.valid, fig.alt_med, fig.alt_p95, fig.dir_med);
  }
  EXPECT_GE(on.valid, 95.0);
  EXPECT_LE(on.alt_med, 1.0);
  EXPECT_LE(on.alt_p95, 2.5);
  EXPECT_LE(on.dir_med, 1.0);
  // What the compensation replaces: the level-camera geometry is several times worse.
  EXPECT_GT(off.alt_med, 3.0 * on.alt_med);
  EXPECT_GT(off.dir_med, 3.0 * on.dir_med);

  // The rotation removed is reported per pair and follows the truth's attitude rates.
  auto truth = readCsvColumns(bundle + "/truth.csv");
  struct RateErrors {
    std::vector<double> roll, pitch, yaw;
    std::size_t pairs = 0;
  };
  const auto rateErrors = [&](const std::string& out) {
    auto alt = readCsvColumns(out + "/altitude.csv");
    RateErrors e;
    e.pairs = alt["frame"].size();
    for (std::size_t i = 1; i < alt["frame"].size(); ++i) {
      // Every pair whose roll and pitch change was removed (from the gyro or the skyline).
      if (!std::isfinite(alt["roll_rate_deg_s"][i])) continue;
      e.roll.push_back(std::abs(alt["roll_rate_deg_s"][i] - truth["roll_rate_true_deg_s"][i]));
      e.pitch.push_back(std::abs(alt["pitch_rate_deg_s"][i] - truth["pitch_rate_true_deg_s"][i]));
      e.yaw.push_back(std::abs(alt["yaw_rate_deg_s"][i] - truth["yaw_rate_true_deg_s"][i]));
    }
    return e;
  };
  const RateErrors e = rateErrors(dir + "/skyline"), v = rateErrors(dir + "/vectors_yaw");
  std::printf("[attitude] %-12s rate err median roll %.3f pitch %.3f yaw %.3f deg/s (p95 %.3f); yaw from the "
              "vectors alone median %.3f p95 %.3f deg/s\n",
              f.name, quantile(e.roll, 0.5), quantile(e.pitch, 0.5), quantile(e.yaw, 0.5), quantile(e.yaw, 0.95),
              quantile(v.yaw, 0.5), quantile(v.yaw, 0.95));
  EXPECT_GE(e.roll.size(), e.pairs * 9 / 10);
  EXPECT_LE(quantile(e.roll, 0.5), 0.3);
  EXPECT_LE(quantile(e.pitch, 0.5), 0.3);
  EXPECT_LE(quantile(e.yaw, 0.5), 0.3);
  // 0.03-0.05 deg/s on these flights; a homography built at a skyline's offset read as pitch
  // (18 degrees on the shore flight) put 1.3 deg/s of error into the yaw.
  EXPECT_LE(quantile(e.yaw, 0.5), 0.1);
  // Both cameras see the yaw: the two measurements together are better than the vectors' alone
  // (0.036-0.044 against 0.042-0.080 deg/s median on these flights), and the altitude no worse.
  EXPECT_LT(quantile(e.yaw, 0.5), quantile(v.yaw, 0.5));
  EXPECT_LT(quantile(e.yaw, 0.95), quantile(v.yaw, 0.95));
  const Figures vf = figures(dir + "/vectors_yaw", bundle);
  EXPECT_LE(on.alt_p95, vf.alt_p95 * 1.05);
  EXPECT_LE(on.alt_med, vf.alt_med * 1.05);

  // Each pair says how its yaw was measured: with the gyro working, mostly both cameras together;
  // with its yaw left out, the vectors alone; with compensation off, none removed.
  const std::map<std::string, int> fused = yawSources(dir + "/skyline"), alone = yawSources(dir + "/vectors_yaw"),
                                   none = yawSources(dir + "/off");
  const auto count = [](const std::map<std::string, int>& m, const char* k) {
    const auto it = m.find(k);
    return it == m.end() ? 0 : it->second;
  };
  const int pairs = static_cast<int>(e.pairs) - 1;
  std::printf("[attitude] %-12s yaw_source: fused %d, vectors_not_gyro %d, vectors %d, gyro %d, none %d of %d\n",
              f.name, count(fused, "fused"), count(fused, "vectors_not_gyro"), count(fused, "vectors"),
              count(fused, "gyro"), count(fused, "none"), pairs);
  EXPECT_GE(count(fused, "fused"), pairs / 2);
  EXPECT_EQ(count(alone, "vectors"), pairs);
  EXPECT_EQ(count(none, "none"), pairs);

  // The pitch law flies the vertical height: delta_h = target - height_m, said in control.csv.
  auto ctl = readCsvColumns(dir + "/skyline/control.csv");
  const std::string control_text = readFile(dir + "/skyline/control.csv");
  EXPECT_NE(control_text.find(",vertical\n"), std::string::npos);
  EXPECT_EQ(control_text.find(",depth\n"), std::string::npos);
}

INSTANTIATE_TEST_SUITE_P(Gentle, AttitudeFlights,
                         ::testing::Values(Flight{"flat30_roads", "flat", "aerial_construction_roads_1.jpg", 30},
                                           Flight{"hills30_farm", "hills", "aerial_farm_road_nir_1.jpg", 30},
                                           Flight{"ridge30_farm", "hills", "aerial_farm_road_nir_1.jpg", 30,
                                                  "horizon_mountains_meadow_1.jpg", "photo"},
                                           Flight{"haze40_roads", "flat", "aerial_construction_roads_1.jpg", 40,
                                                  "horizon_aerial_city_tilted_haze_1.jpg", "photo"},
                                           // The island's shore 160-200 px below the centre: a
                                           // skyline off the centre for good, not pitch.
                                           Flight{"shore30_roads", "flat", "aerial_construction_roads_1.jpg", 30,
                                                  "horizon_sea_island_1.jpg", "photo"}),
                         [](const ::testing::TestParamInfo<Flight>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace monoalt::test
