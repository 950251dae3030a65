// Bad input (SPEC section 11): each gives one clear line naming the file or key and a non-zero
// exit, or is skipped and counted; nothing crashes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::test {
namespace {

namespace fs = std::filesystem;

class BadInput : public ::testing::Test {
protected:
  // Per test, not per suite: ctest runs each test in its own process, in parallel.
  void SetUp() override {
    root_ = scratchDir(std::string("bad_input_") + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    good_ = root_ + "/good";
    const CommandResult r = runMonoalt("simulate --quiet --texture '" + dataPath("textures/aerial_island_town_1.jpg") +
                                       "' --out '" + good_ + "' --duration 0.5 --heading 270");
    ASSERT_EQ(r.exit_code, 0) << r.output;
  }
  /// A copy of the good bundle to damage.
  std::string copyBundle(const std::string& name) {
    const std::string dir = root_ + "/" + name;
    fs::remove_all(dir);
    fs::copy(good_, dir, fs::copy_options::recursive);
    return dir;
  }
  static void writeFile(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
  }
  static CommandResult replay(const std::string& bundle, const std::string& extra = "") {
    return runMonoalt("replay --quiet '" + bundle + "' --out '" + bundle + "-out' " + extra);
  }
  /// The error is one line that names `what` (a file or key).
  static void expectOneLineError(const CommandResult& r, const std::string& what) {
    EXPECT_NE(r.exit_code, 0) << r.output;
    EXPECT_NE(r.exit_code, -1) << "crashed: " << r.output;
    std::size_t error_lines = 0;
    bool named = false;
    std::istringstream in(r.output);
    for (std::string line; std::getline(in, line);) {
      if (line.find("error") == std::string::npos) continue;
      ++error_lines;
      named = named || line.find(what) != std::string::npos;
    }
    EXPECT_GE(error_lines, 1U) << r.output;
    EXPECT_TRUE(named) << "no error line names " << what << ":\n" << r.output;
  }
  std::string root_, good_;
};

TEST_F(BadInput, GoodBundleReplays) {
  const CommandResult r = replay(copyBundle("ok"));
  EXPECT_EQ(r.exit_code, 0) << r.output;
}

TEST_F(BadInput, MissingBundleFile) {
  for (const char* f : {"down.mkv", "down.csv", "gps.nmea"}) {
    const std::string b = copyBundle(std::string("missing_") + f);
    fs::remove(b + "/" + f);
    expectOneLineError(replay(b), f);
  }
  expectOneLineError(replay(root_ + "/no_such_bundle"), "no_such_bundle");
}

TEST_F(BadInput, VideoThatEndsEarlyKeepsTheFramesBefore) {
  const std::string b = copyBundle("truncated");
  const auto size = fs::file_size(b + "/down.mkv");
  fs::resize_file(b + "/down.mkv", size / 2);
  const CommandResult r = replay(b);
  expectOneLineError(r, "down.mkv");
  // Nothing recorded is lost: the frames decoded before the damage are in altitude.csv.
  const auto rows = readCsvColumns(b + "-out/altitude.csv");
  ASSERT_TRUE(rows.count("frame"));
  EXPECT_GT(rows.at("frame").size(), 2U);
}

TEST_F(BadInput, FramesCsvWithTooManyOrTooFewRows) {
  {
    const std::string b = copyBundle("csv_long");
    std::string csv = readFile(b + "/down.csv");
    csv += "15,1780000000.600000\n16,1780000000.700000\n";
    writeFile(b + "/down.csv", csv);
    expectOneLineError(replay(b), "down.csv");
  }
  {
    const std::string b = copyBundle("csv_short");
    std::string csv = readFile(b + "/down.csv");
    csv = csv.substr(0, csv.rfind('\n', csv.size() - 2) + 1);  // drop the last row
    writeFile(b + "/down.csv", csv);
    expectOneLineError(replay(b), "down.csv");
  }
  {
    const std::string b = copyBundle("csv_backwards");
    writeFile(b + "/down.csv", "frame,utc\n0,100.0\n1,99.0\n");
    expectOneLineError(replay(b), "down.csv:3");
  }
}

TEST_F(BadInput, NmeaGarbageIsCountedAndNoAltitudeIsInvented) {
  const std::string b = copyBundle("nmea_garbage");
  writeFile(b + "/gps.nmea", "this is not NMEA\n$GPRMC,garbage*00\n\x01\x02\x03\xff\n$GPGGA,123519,4807.038,N*47\n");
  const CommandResult r = replay(b);
  EXPECT_EQ(r.exit_code, 0) << r.output;  // the video is fine: replay runs, with a warning
  EXPECT_NE(r.output.find("gps.nmea"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("4 rejected"), std::string::npos) << r.output;
  const auto alt = readCsvColumns(b + "-out/altitude.csv");
  for (double v : alt.at("valid")) EXPECT_EQ(v, 0.0);
  // Without altitude the pitch output stays neutral (failsafe), whatever the mode.
  const auto ctl = readCsvColumns(b + "-out/control.csv");
  for (double v : ctl.at("pitch_v")) EXPECT_EQ(v, 2.5);
}

TEST_F(BadInput, ConfigWithWrongTypeOrRangeNamesTheKey) {
  const std::string b = copyBundle("config");
  writeFile(b + "/bad_type.yaml", "down:\n  sobel_threshold: lots\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_type.yaml'"), "down.sobel_threshold");
  writeFile(b + "/bad_range.yaml", "gps:\n  max_age_s: -3\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_range.yaml'"), "gps.max_age_s");
  writeFile(b + "/bad_yaml.yaml", "down: [unclosed\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_yaml.yaml'"), "bad_yaml.yaml");
  expectOneLineError(replay(b, "--set down.field=middle"), "down.field");
  expectOneLineError(replay(b, "--config '" + b + "/does_not_exist.yaml'"), "does_not_exist.yaml");
}

TEST_F(BadInput, UnknownKeyIsAWarningNotAnError) {
  const std::string b = copyBundle("unknown_key");
  writeFile(b + "/extra.yaml", "down:\n  sobel_treshold: 100\n");
  const CommandResult r = replay(b, "--config '" + b + "/extra.yaml'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("unknown key 'down.sobel_treshold'"), std::string::npos) << r.output;
}

TEST_F(BadInput, CorruptTruthIsWarnedAboutNeverFatal) {
  const std::string b = copyBundle("bad_truth");
  writeFile(b + "/truth.csv", "frame,utc\n0,1,2,3\n");
  const CommandResult r = replay(b);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("truth.csv"), std::string::npos) << r.output;
}

// OpenCV's imgcodecs and highgui live in libmonoalt_cvgui.so beside the binary, loaded only when
// needed: a binary without it replays (so replay never maps them), and simulate, which reads a JPEG
// with them, says in one line which module it could not load.
TEST_F(BadInput, WithoutTheCvGuiModuleReplayRunsAndSimulateNamesTheModule) {
  const std::string bin = root_ + "/bin";
  fs::create_directories(bin);
  fs::copy_file(monoaltBinary(), bin + "/monoalt", fs::copy_options::overwrite_existing);
  const std::string bundle = copyBundle("no_module");
  const CommandResult r =
      runCommand("'" + bin + "/monoalt' replay --quiet '" + bundle + "' --out '" + bundle + "-out'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(fs::exists(bundle + "-out/altitude.png")) << r.output;
  const CommandResult s = runCommand("'" + bin + "/monoalt' simulate --quiet --texture '" +
                                     dataPath("textures/aerial_island_town_1.jpg") + "' --out '" + root_ +
                                     "/sim' --duration 0.5");
  expectOneLineError(s, "libmonoalt_cvgui.so");
}

}  // namespace
}  // namespace monoalt::test
