// `monoalt import` (issue 16 item 1): a simulated flight turned into the kind of file a capture
// card's software writes (MJPEG in AVI, or in Matroska with the capture's own timestamps), imported
// with its NMEA log, then replayed against the simulator's truth.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

namespace fs = std::filesystem;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? NAN : v[v.size() / 2];
}

std::string q(const std::string& s) { return "'" + s + "'"; }

/// A 3 s flight at 30 m over a real photograph, lossless, with its truth.
std::string simulateFlight(const std::string& dir, const std::string& extra = "") {
  const std::string bundle = dir + "/flight";
  const CommandResult r = runMonoalt("simulate --quiet --texture " + q(dataPath("textures/aerial_island_town_1.jpg")) +
                                     " --out " + q(bundle) + " --altitude 30 --speed 11 --duration 3 --seed 3 " + extra);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  return bundle;
}

/// ffmpeg from the command line: what made the user's file, independent of monoalt's writer.
void ffmpeg(const std::string& args) {
  const CommandResult r = runCommand("ffmpeg -nostdin -loglevel error -y " + args);
  ASSERT_EQ(r.exit_code, 0) << r.output;
}

std::string firstUtc(const std::string& bundle) {
  return std::to_string(readCsvColumns(bundle + "/down.csv").at("utc").front());
}

/// Median altitude error (%) of a replay of `bundle` against `truth_bundle`'s truth.csv, the
/// frames matched by time; and the valid fraction of pairs.
struct Accuracy {
  double median_pct = NAN;
  double valid_fraction = 0.0;
};
Accuracy replayAgainstTruth(const std::string& bundle, const std::string& truth_bundle, const std::string& out) {
  const CommandResult r = runMonoalt("replay --quiet --no-plot " + q(bundle) + " --out " + q(out));
  EXPECT_EQ(r.exit_code, 0) << r.output;
  const auto alt = readCsvColumns(out + "/altitude.csv");
  const auto truth = readCsvColumns(truth_bundle + "/truth.csv");
  std::vector<double> err;
  std::size_t valid = 0;
  const auto& tu = truth.at("utc");
  for (std::size_t i = 1; i < alt.at("utc").size(); ++i) {
    if (alt.at("valid")[i] != 1.0) continue;
    ++valid;
    const auto at = std::min_element(tu.begin(), tu.end(), [&](double a, double b) {
      return std::abs(a - alt.at("utc")[i]) < std::abs(b - alt.at("utc")[i]);
    });
    EXPECT_LT(std::abs(*at - alt.at("utc")[i]), 1e-3) << "frame " << i << " has no truth at its time";
    const double h = truth.at("altitude_true_m")[static_cast<std::size_t>(at - tu.begin())];
    err.push_back(100.0 * std::abs(alt.at("altitude_raw_m")[i] - h) / h);
  }
  return {median(err), static_cast<double>(valid) / static_cast<double>(alt.at("utc").size() - 1)};
}

class Import : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = scratchDir(std::string("import_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
  }
  std::string dir_;
};

TEST_F(Import, AnMjpegAviFromACaptureCardReplaysWithinOnePercent) {
  const std::string flight = simulateFlight(dir_);
  const std::string avi = dir_ + "/capture.avi";
  ffmpeg("-i " + q(flight + "/down.mkv") + " -c:v mjpeg -q:v 2 -r 30000/1001 " + q(avi));
  const std::string bundle = dir_ + "/imported";
  const CommandResult imp = runMonoalt("import --quiet --down " + q(avi) + " --nmea " + q(flight + "/gps.nmea") +
                                       " --out " + q(bundle) + " --start-utc " + firstUtc(flight));
  ASSERT_EQ(imp.exit_code, 0) << imp.output;
  // Every picture kept, at the simulated frame times (AVI keeps 1001/30000 s steps exactly).
  const auto original = readCsvColumns(flight + "/down.csv").at("utc");
  const auto imported = readCsvColumns(bundle + "/down.csv").at("utc");
  ASSERT_EQ(imported.size(), original.size());
  for (std::size_t i = 0; i < imported.size(); ++i) EXPECT_NEAR(imported[i], original[i], 2e-6) << i;
  EXPECT_NE(imp.out.find("fields     top first (from the video's motion"), std::string::npos) << imp.out;
  EXPECT_EQ(readFile(bundle + "/gps.nmea"), readFile(flight + "/gps.nmea"));  // the log as recorded
  const std::string yaml = readFile(bundle + "/flight.yaml");
  EXPECT_NE(yaml.find("interlaced: true"), std::string::npos) << yaml;
  EXPECT_NE(yaml.find("field: top"), std::string::npos) << yaml;
  // No focal length given: the default (the simulator's 800 px) is used, and a warning says so.
  EXPECT_NE(imp.err.find("down.focal_length_px is not in"), std::string::npos) << imp.err;

  // As good as the lossless original: the same pairs valid (give or take one), within 1 %.
  const Accuracy original_accuracy = replayAgainstTruth(flight, flight, dir_ + "/original_out");
  const Accuracy a = replayAgainstTruth(bundle, flight, dir_ + "/out");
  std::printf("[import] MJPEG AVI: altitude error median %.3f %% (lossless original %.3f %%), valid %.1f %% (%.1f %%)\n",
              a.median_pct, original_accuracy.median_pct, 100.0 * a.valid_fraction,
              100.0 * original_accuracy.valid_fraction);
  EXPECT_LT(a.median_pct, 1.0);
  EXPECT_GE(a.valid_fraction, original_accuracy.valid_fraction - 1.0 / 89.0);
}

TEST_F(Import, DroppedAndRepeatedPicturesShowInTheFrameTimes) {
  const std::string flight = simulateFlight(dir_);
  // The capture lost picture 20 (Matroska keeps each picture's time, so its gap stays) and sent
  // picture 39 again in the slot of picture 40, as capture software does when it misses one.
  const std::string mkv = dir_ + "/capture.mkv";
  ffmpeg("-i " + q(flight + "/down.mkv") +
         " -filter_complex \"[0:v]split[a][b];[a][b]freezeframes=first=40:last=40:replace=39,"
         "select='not(eq(n\\,20))'\" -fps_mode passthrough -c:v mjpeg -q:v 2 " +
         q(mkv));
  const std::string bundle = dir_ + "/imported";
  const CommandResult imp = runMonoalt("import --quiet --down " + q(mkv) + " --nmea " + q(flight + "/gps.nmea") +
                                       " --out " + q(bundle) + " --start-utc " + firstUtc(flight));
  ASSERT_EQ(imp.exit_code, 0) << imp.output;
  const auto original = readCsvColumns(flight + "/down.csv").at("utc");
  const auto imported = readCsvColumns(bundle + "/down.csv").at("utc");
  // 89 pictures in the file, one of them a repeat: 88 frames, two slots empty.
  ASSERT_EQ(imported.size(), original.size() - 2);
  EXPECT_NE(imp.out.find("2 dropped in 2 gaps, 1 repeated"), std::string::npos) << imp.out;
  // Matroska's millisecond times are put back on the camera's frame grid.
  EXPECT_NE(imp.out.find("on a regular frame grid"), std::string::npos) << imp.out;
  for (std::size_t i = 0; i < imported.size(); ++i) {
    const std::size_t slot = i < 20 ? i : i < 39 ? i + 1 : i + 2;
    EXPECT_NEAR(imported[i], original[slot], 1e-4) << "frame " << i;
  }
  const Accuracy a = replayAgainstTruth(bundle, flight, dir_ + "/out");
  EXPECT_LT(a.median_pct, 1.0);
}

TEST_F(Import, TheFieldOrderIsFoundFromTheMotion) {
  const std::string flight = simulateFlight(dir_);
  // One row up: the odd rows (the second field) become the even ones, so the bottom field is first.
  const std::string bottom = dir_ + "/bottom_first.mkv";
  ffmpeg("-i " + q(flight + "/down.mkv") + " -vf \"crop=iw:ih-1:0:1,pad=iw:ih+1:0:0\" -c:v ffv1 " + q(bottom));
  const std::string bundle = dir_ + "/imported";
  const CommandResult imp = runMonoalt("import --quiet --down " + q(bottom) + " --nmea " + q(flight + "/gps.nmea") +
                                       " --out " + q(bundle) + " --start-utc " + firstUtc(flight));
  ASSERT_EQ(imp.exit_code, 0) << imp.output;
  EXPECT_NE(imp.out.find("fields     bottom first (from the video's motion"), std::string::npos) << imp.out;
  EXPECT_NE(readFile(bundle + "/flight.yaml").find("field: bottom"), std::string::npos);
  EXPECT_NE(imp.out.find("on a regular frame grid"), std::string::npos) << imp.out;
  const Accuracy a = replayAgainstTruth(bundle, flight, dir_ + "/out");
  EXPECT_LT(a.median_pct, 1.0);

  const std::string progressive = simulateFlight(dir_ + "/p", "--progressive");
  const CommandResult p = runMonoalt("import --quiet --down " + q(progressive + "/down.mkv") + " --nmea " +
                                     q(progressive + "/gps.nmea") + " --out " + q(dir_ + "/p/imported") +
                                     " --start-utc " + firstUtc(progressive));
  ASSERT_EQ(p.exit_code, 0) << p.output;
  EXPECT_NE(p.out.find("fields     progressive (from the video's motion"), std::string::npos) << p.out;
  EXPECT_NE(readFile(dir_ + "/p/imported/flight.yaml").find("interlaced: false"), std::string::npos);
}

TEST_F(Import, TheStartComesFromTheFileElseTheLogAndTheConfigBecomesFlightYaml) {
  const std::string flight = simulateFlight(dir_);
  const double t0 = readCsvColumns(flight + "/down.csv").at("utc").front();
  // A DVR's MP4 carries its creation time: 1780000000 s is 2026-05-28T20:26:40Z.
  char created[64];
  std::snprintf(created, sizeof created, "2026-05-28T20:26:%09.6fZ", 40.0 + (t0 - 1780000000.0));
  const std::string mp4 = dir_ + "/dvr.mp4";
  ffmpeg("-i " + q(flight + "/down.mkv") + " -c:v mjpeg -q:v 2 -metadata creation_time=" + created + " " + q(mp4));
  const std::string config = writeFile(dir_ + "/camera.yaml", "down:\n  focal_length_px: 800.0\n");
  const CommandResult a = runMonoalt("import --quiet --down " + q(mp4) + " --nmea " + q(flight + "/gps.nmea") +
                                     " --out " + q(dir_ + "/a") + " --config " + q(config));
  ASSERT_EQ(a.exit_code, 0) << a.output;
  EXPECT_NE(a.err.find("creation time"), std::string::npos) << a.err;
  EXPECT_NEAR(readCsvColumns(dir_ + "/a/down.csv").at("utc").front(), t0, 1e-3);
  const std::string yaml = readFile(dir_ + "/a/flight.yaml");
  EXPECT_NE(yaml.find("focal_length_px: 800"), std::string::npos) << yaml;
  EXPECT_EQ(a.err.find("down.focal_length_px is not in"), std::string::npos) << a.err;
  EXPECT_LT(replayAgainstTruth(dir_ + "/a", flight, dir_ + "/a_out").median_pct, 1.0);

  // No time in the file: the log's first fix, said in a warning.
  const std::string avi = dir_ + "/capture.avi";
  ffmpeg("-i " + q(flight + "/down.mkv") + " -c:v mjpeg -q:v 2 " + q(avi));
  const CommandResult b = runMonoalt("import --quiet --down " + q(avi) + " --nmea " + q(flight + "/gps.nmea") +
                                     " --out " + q(dir_ + "/b"));
  ASSERT_EQ(b.exit_code, 0) << b.output;
  EXPECT_NE(b.err.find("frame times start at the log's first fix"), std::string::npos) << b.err;
}

TEST_F(Import, ALogThatDoesNotOverlapTheVideoIsRefusedInOneLineAndNothingIsLeft) {
  const std::string flight = simulateFlight(dir_);
  const double t0 = readCsvColumns(flight + "/down.csv").at("utc").front();
  const std::string out = dir_ + "/imported";
  const CommandResult r = runMonoalt("import --quiet --down " + q(flight + "/down.mkv") + " --nmea " +
                                     q(flight + "/gps.nmea") + " --out " + q(out) + " --start-utc " +
                                     std::to_string(t0 + 86400.0));
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("monoalt: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("do not overlap"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));

  const CommandResult bad = runMonoalt("import --quiet --down " + q(flight + "/down.mkv") + " --nmea " +
                                       q(flight + "/gps.nmea") + " --out " + q(out) + " --start-utc yesterday");
  EXPECT_EQ(bad.exit_code, 2) << bad.output;
  EXPECT_NE(bad.err.find("--start-utc: cannot read \"yesterday\""), std::string::npos) << bad.err;

  const CommandResult missing = runMonoalt("import --quiet --down " + q(dir_ + "/nope.avi") + " --nmea " +
                                           q(flight + "/gps.nmea") + " --out " + q(out) + " --start-utc 0");
  EXPECT_EQ(missing.exit_code, 1) << missing.output;
  EXPECT_NE(missing.err.find("nope.avi: cannot read video file"), std::string::npos) << missing.err;
  EXPECT_FALSE(fs::exists(out));
}

}  // namespace
}  // namespace monoalt::test
