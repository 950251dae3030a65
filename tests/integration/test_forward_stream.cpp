// The forward camera end to end: `monoalt simulate --horizon` then `monoalt replay`: skyline.csv
// against the simulator's truth, the roll law of SPEC section 7 row by row, the skyline failsafe,
// and the forward stream's bad input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <opencv2/videoio.hpp>

#include "monoalt/control/laws.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

namespace fs = std::filesystem;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? std::nan("") : v[v.size() / 2];
}

/// A simulated flight (2 s unless the arguments say) into `dir`/flight, with a forward camera if
/// `forward_args` give one; the command's result.
CommandResult simulateFlight(const std::string& dir, const std::string& forward_args, double duration_s = 2.0) {
  const CommandResult r =
      runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_farm_road_nir_1.jpg") + "' --out '" + dir +
                 "/flight' --seed 3 --duration " + std::to_string(duration_s) + " " + forward_args);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return r;
}

/// The same with a forward camera; returns the bundle directory.
std::string simulateWithForward(const std::string& dir, const std::string& forward_args, double duration_s = 2.0) {
  simulateFlight(dir, forward_args, duration_s);
  return dir + "/flight";
}

/// Every control.csv row's roll voltage is the roll law applied to the latest valid skyline no
/// older than the failsafe time, else neutral (SPEC section 7). Returns the rows checked in AUTO.
int expectRollLawRowByRow(const std::string& out_dir, double timeout_s = 0.5) {
  auto sky = readCsvColumns(out_dir + "/skyline.csv");
  auto ctl = readCsvColumns(out_dir + "/control.csv");
  const std::size_t n_sky = sky["frame"].size();
  int driven = 0;
  std::size_t next = 0;
  double roll = std::nan(""), roll_utc = std::nan("");
  for (std::size_t i = 0; i < ctl["utc"].size(); ++i) {
    const double t = ctl["utc"][i];
    while (next < n_sky && sky["utc"][next] <= t) {
      if (sky["valid"][next] == 1.0) {
        roll = sky["roll_deg"][next];
        roll_utc = sky["utc"][next];
      }
      ++next;
    }
    const bool fresh = std::isfinite(roll) && t - roll_utc <= timeout_s;
    const double expected = fresh ? control::rollVoltage(roll, {}) : 2.5;
    // roll_deg is printed to 1e-4 degree and roll_v to 1e-4 V.
    EXPECT_NEAR(ctl["roll_v"][i], expected, 0.5e-4 + 0.05 * 0.5e-4 + 1e-9) << "control row " << i;
    EXPECT_GE(ctl["roll_v"][i], control::kMin_v);
    EXPECT_LE(ctl["roll_v"][i], control::kMax_v);
    if (fresh) ++driven;
  }
  return driven;
}

TEST(ForwardStream, KnownHorizonLineIsRecoveredAndDrivesTheRollLaw) {
  const std::string dir = scratchDir("forward_line");
  const std::string bundle =
      simulateWithForward(dir, "--horizon '" + dataPath("horizon/horizon_sea_island_1.jpg") +
                                   "' --forward-scene line --roll-amplitude 25 --roll-period 3 --pitch-amplitude 4");
  const CommandResult r = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("err roll"), std::string::npos) << r.output;

  auto sky = readCsvColumns(dir + "/out/skyline.csv");
  auto truth = readCsvColumns(bundle + "/forward_truth.csv");
  ASSERT_EQ(sky["frame"].size(), truth["frame"].size());
  ASSERT_GE(sky["frame"].size(), 59U);
  std::vector<double> roll_err, offset_err;
  double max_roll = 0.0;
  for (std::size_t i = 0; i < sky["frame"].size(); ++i) {
    EXPECT_EQ(sky["utc"][i], truth["utc"][i]);
    max_roll = std::max(max_roll, std::abs(truth["roll_true_deg"][i]));
    if (sky["valid"][i] != 1.0) continue;
    roll_err.push_back(std::abs(sky["roll_deg"][i] - truth["roll_true_deg"][i]));
    offset_err.push_back(std::abs(sky["horizon_offset_px"][i] - truth["horizon_offset_true_px"][i]));
  }
  std::printf("[forward] line scene: valid %zu/%zu, roll err median %.4f deg max %.4f, offset err median %.3f px "
              "max %.3f (|roll| up to %.1f deg)\n",
              roll_err.size(), sky["frame"].size(), median(roll_err),
              *std::max_element(roll_err.begin(), roll_err.end()), median(offset_err),
              *std::max_element(offset_err.begin(), offset_err.end()), max_roll);
  EXPECT_GT(max_roll, 25.0);  // the schedule reaches well into the envelope
  EXPECT_GE(roll_err.size(), sky["frame"].size() * 95 / 100);
  EXPECT_LE(median(roll_err), 0.5);
  EXPECT_LE(median(offset_err), 2.0);
  EXPECT_GT(expectRollLawRowByRow(dir + "/out"), 100);

  // Both streams interleave in control.csv: one row per frame of either camera, in time order.
  auto ctl = readCsvColumns(dir + "/out/control.csv");
  auto alt = readCsvColumns(dir + "/out/altitude.csv");
  EXPECT_EQ(ctl["utc"].size(), alt["frame"].size() + sky["frame"].size());
  EXPECT_TRUE(std::is_sorted(ctl["utc"].begin(), ctl["utc"].end()));

  // Same input, same config: byte-identical outputs, the forward stream included.
  ASSERT_EQ(runMonoalt("replay --quiet --no-plot '" + bundle + "' --out '" + dir + "/again'").exit_code, 0);
  for (const char* f : {"altitude.csv", "skyline.csv", "control.csv", "report.html"}) {
    EXPECT_EQ(readFile(dir + "/out/" + f), readFile(dir + "/again/" + f)) << f;
  }
}

TEST(ForwardStream, RolledLandscapePhotographFollowsTheSchedule) {
  const std::string dir = scratchDir("forward_photo");
  const std::string bundle = simulateWithForward(
      dir, "--horizon '" + dataPath("horizon/horizon_lake_pier_dusk_1.jpg") +
               "' --horizon-row 0.45 --roll-amplitude 30 --roll-period 4 --pitch-amplitude 2");
  const CommandResult r = runMonoalt("replay --quiet --overlay '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto sky = readCsvColumns(dir + "/out/skyline.csv");
  auto truth = readCsvColumns(bundle + "/forward_truth.csv");
  ASSERT_EQ(sky["frame"].size(), truth["frame"].size());
  // The photograph's own horizon may not be exactly level: its tilt is one constant offset.
  std::vector<double> diff;
  for (std::size_t i = 0; i < sky["frame"].size(); ++i) {
    EXPECT_TRUE(std::isnan(truth["horizon_offset_true_px"][i]));  // unknown for a photograph
    if (sky["valid"][i] == 1.0) diff.push_back(sky["roll_deg"][i] - truth["roll_true_deg"][i]);
  }
  ASSERT_GE(diff.size(), sky["frame"].size() * 95 / 100);
  const double tilt = median(diff);
  std::vector<double> err;
  for (double d : diff) err.push_back(std::abs(d - tilt));
  std::printf("[forward] lake photo: valid %zu/%zu, photo tilt %.3f deg, roll err median %.4f deg max %.4f\n",
              diff.size(), sky["frame"].size(), tilt, median(err), *std::max_element(err.begin(), err.end()));
  EXPECT_LT(std::abs(tilt), 2.0);
  EXPECT_LE(median(err), 0.5);
  expectRollLawRowByRow(dir + "/out");

  // The overlay video holds both cameras side by side, one frame per downward frame.
  cv::VideoCapture overlay(dir + "/out/overlay.mkv");
  ASSERT_TRUE(overlay.isOpened());
  EXPECT_EQ(overlay.get(cv::CAP_PROP_FRAME_WIDTH), 1280);
  EXPECT_EQ(overlay.get(cv::CAP_PROP_FRAME_HEIGHT), 480);
  int frames = 0;
  for (cv::Mat f; overlay.read(f);) ++frames;
  EXPECT_EQ(frames, static_cast<int>(readCsvColumns(bundle + "/down.csv")["frame"].size()));
}

/// A forward camera that sees nothing (lens covered): black frames with sensor noise.
void writeCoveredForwardCamera(const std::string& bundle, int frames, double t0) {
  cv::VideoWriter video(bundle + "/forward.mkv", cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
                        30000.0 / 1001.0, {640, 480}, true);
  ASSERT_TRUE(video.isOpened());
  cv::RNG rng(5);
  std::ofstream csv(bundle + "/forward.csv");
  csv << "frame,utc\n";
  for (int k = 0; k < frames; ++k) {
    cv::Mat f(480, 640, CV_8UC3);
    rng.fill(f, cv::RNG::UNIFORM, 0, 12);
    video.write(f);
    char row[64];
    std::snprintf(row, sizeof row, "%d,%.6f\n", k, t0 + k * 1001.0 / 30000.0);
    csv << row;
  }
}

TEST(ForwardStream, CoveredLensIsNeverAHorizonAndHoldsRollNeutral) {
  const std::string dir = scratchDir("forward_covered");
  const std::string bundle = simulateWithForward(dir, "");
  ASSERT_FALSE(fs::exists(bundle + "/forward.mkv"));
  writeCoveredForwardCamera(bundle, 40, 1780000000.0 + 0.01);
  const CommandResult r = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("valid skyline     0 of 40"), std::string::npos) << r.output;
  auto sky = readCsvColumns(dir + "/out/skyline.csv");
  ASSERT_EQ(sky["frame"].size(), 40U);
  for (std::size_t i = 0; i < 40; ++i) {
    EXPECT_EQ(sky["valid"][i], 0.0);
    EXPECT_TRUE(std::isnan(sky["roll_deg"][i]));
  }
  auto ctl = readCsvColumns(dir + "/out/control.csv");
  for (double v : ctl["roll_v"]) EXPECT_EQ(v, 2.5);
  // The altitude still runs: the pitch law does not depend on the forward camera.
  auto alt = readCsvColumns(dir + "/out/altitude.csv");
  double valid = 0;
  for (double v : alt["valid"]) valid += v;
  EXPECT_GT(valid, 50);
}

TEST(ForwardStream, BundleWithoutForwardCameraReplaysItsAltitude) {
  const std::string dir = scratchDir("forward_none");
  const std::string bundle = simulateWithForward(dir, "");
  const CommandResult r = runMonoalt("replay --quiet '" + bundle + "' --out '" + dir + "/out'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("forward camera    none"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir + "/out/skyline.csv"));
  auto ctl = readCsvColumns(dir + "/out/control.csv");
  auto alt = readCsvColumns(dir + "/out/altitude.csv");
  EXPECT_EQ(ctl["utc"].size(), alt["frame"].size());
  for (double v : ctl["roll_v"]) EXPECT_EQ(v, 2.5);
}

TEST(ForwardStream, AFlightWithoutForwardCameraSimulatedOverOneWithItDoesNotKeepItsForwardFiles) {
  // A new user's slip from the last trial: the second flight rewrote the downward files and left
  // the first one's forward camera, whose roll replay then removed from the second flight's pairs
  // (median 50.7 % off, with no word). The forward files go, and simulate says so.
  const std::string dir = scratchDir("forward_stale");
  simulateWithForward(
      dir, "--horizon '" + dataPath("horizon/horizon_lake_pier_dusk_1.jpg") + "' --roll-amplitude 20 --roll-period 2",
      1.0);
  ASSERT_TRUE(fs::exists(dir + "/flight/forward.mkv"));
  const CommandResult again = simulateFlight(dir, "", 1.0);
  EXPECT_NE(again.err.find("warning: " + dir +
                           "/flight: removed forward.mkv, forward.csv, forward_truth.csv of "
                           "an earlier flight (this one has no forward camera)"),
            std::string::npos)
      << again.output;
  for (const char* f : {"forward.mkv", "forward.csv", "forward_truth.csv"})
    EXPECT_FALSE(fs::exists(dir + "/flight/" + f));
  const CommandResult r = runMonoalt("replay --quiet '" + dir + "/flight' --out '" + dir + "/out'");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("forward camera    none"), std::string::npos) << r.output;
}

TEST(ForwardStream, ForwardVideoWithoutItsCsvOrWithADisagreeingOneIsAnError) {
  const std::string dir = scratchDir("forward_bad");
  const std::string bundle = simulateWithForward(
      dir, "--horizon '" + dataPath("horizon/horizon_sea_island_1.jpg") + "' --forward-scene line", 0.5);
  auto errorLineNames = [](const CommandResult& r, const std::string& what) {
    std::istringstream in(r.output);
    for (std::string line; std::getline(in, line);) {
      if (line.find("error") != std::string::npos && line.find(what) != std::string::npos) return true;
    }
    return false;
  };
  auto copy = [&](const std::string& name) {
    const std::string d = dir + "/" + name;
    fs::copy(bundle, d, fs::copy_options::recursive);
    return d;
  };
  {
    const std::string b = copy("no_csv");
    fs::remove(b + "/forward.csv");
    const CommandResult r = runMonoalt("replay --quiet '" + b + "' --out '" + b + "-out'");
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_TRUE(errorLineNames(r, "forward.mkv")) << r.output;
  }
  {
    const std::string b = copy("no_video");
    fs::remove(b + "/forward.mkv");
    const CommandResult r = runMonoalt("replay --quiet '" + b + "' --out '" + b + "-out'");
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_TRUE(errorLineNames(r, "forward.csv")) << r.output;
  }
  {
    // Three frame rows more than the video holds.
    const std::string b = copy("long_csv");
    std::string csv = readFile(b + "/forward.csv");
    auto rows = readCsvColumns(b + "/forward.csv");
    const std::size_t n = rows["frame"].size();
    for (std::size_t k = n; k < n + 3; ++k) {
      char row[64];
      std::snprintf(row, sizeof row, "%zu,%.6f\n", k, rows["utc"][n - 1] + double(k - n + 1) * 0.0333667);
      csv += row;
    }
    writeFile(b + "/forward.csv", csv);
    const CommandResult r = runMonoalt("replay --quiet '" + b + "' --out '" + b + "-out'");
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_TRUE(errorLineNames(r, "forward")) << r.output;
    // Everything before the fault was written.
    EXPECT_EQ(readCsvColumns(b + "-out/skyline.csv")["frame"].size(), n);
  }
}

}  // namespace
}  // namespace monoalt::test
