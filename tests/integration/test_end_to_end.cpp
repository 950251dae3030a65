// End to end: `monoalt simulate` over real aerial photographs, then `monoalt replay`, checked
// against the simulator's truth with the accuracy bounds of SPEC section 10.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "support/process.hpp"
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

TEST_P(EndToEnd, ReplayMeetsTheAccuracyOfSpecSection10) {
  const Scenario& s = GetParam();
  const std::string dir = scratchDir(std::string("e2e_") + s.name);
  const std::string bundle = dir + "/flight";
  char args[1024];
  std::snprintf(args, sizeof args,
                "simulate --quiet --texture '%s' --out '%s' --altitude %g --speed %g --crab %g --heading %g "
                "--terrain %s --duration 2 --seed 7",
                dataPath(std::string("textures/") + s.texture).c_str(), bundle.c_str(), s.altitude_m, s.speed_mps,
                s.crab_deg, s.heading_deg, s.terrain);
  const CommandResult sim = runMonoalt(args);
  ASSERT_EQ(sim.exit_code, 0) << sim.output;
  const CommandResult rep = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(rep.exit_code, 0) << rep.output;

  auto alt = readCsvColumns(dir + "/out/altitude.csv");
  auto truth = readCsvColumns(bundle + "/truth.csv");
  ASSERT_EQ(alt["frame"].size(), truth["frame"].size());
  const std::size_t n = alt["frame"].size();
  ASSERT_GE(n, 50U);
  std::vector<double> alt_err, dir_err, speed_err;
  std::size_t valid = 0;
  for (std::size_t i = 1; i < n; ++i) {
    if (alt["valid"][i] != 1.0) continue;
    ++valid;
    const double h = truth["altitude_true_m"][i];
    alt_err.push_back(100.0 * std::abs(alt["altitude_raw_m"][i] - h) / h);
    dir_err.push_back(angleDiff(alt["direction_deg"][i], truth["direction_true_deg"][i]));
    const double v = truth["speed_true_mps"][i];
    speed_err.push_back(100.0 * std::abs(alt["speed_mps"][i] - v) / v);
  }
  const double valid_fraction = double(valid) / double(n - 1);
  ASSERT_FALSE(alt_err.empty()) << rep.output;
  const double alt_med = quantile(alt_err, 0.5), alt_p95 = quantile(alt_err, 0.95);
  const double dir_med = quantile(dir_err, 0.5), speed_med = quantile(speed_err, 0.5);
  // One line per scenario, quoted in the closing note's table.
  std::printf("[accuracy] %-16s valid %5.1f %%  alt err median %.3f %% p95 %.3f %%  speed err median %.3f %%  "
              "direction err median %.3f deg\n",
              s.name, 100.0 * valid_fraction, alt_med, alt_p95, speed_med, dir_med);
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
                      Scenario{"hills30_farm", "aerial_farm_road_nir_1.jpg", 30, 12, -15, 0, "hills"}),
    [](const ::testing::TestParamInfo<Scenario>& p) { return std::string(p.param.name); });

TEST(Replay, IsByteIdenticalRunToRun) {
  const std::string dir = scratchDir("replay_determinism");
  const std::string bundle = dir + "/flight";
  ASSERT_EQ(runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") + "' --out '" +
                       bundle + "' --duration 0.6 --crab 10")
                .exit_code,
            0);
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/a'").exit_code, 0);
  ASSERT_EQ(runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/b'").exit_code, 0);
  for (const char* f : {"altitude.csv", "control.csv"}) {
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
}

}  // namespace
}  // namespace monoalt::test
