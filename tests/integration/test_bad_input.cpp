// Bad input (SPEC section 11): each gives one clear line naming the file or key and a non-zero
// exit, or is skipped and counted; nothing crashes.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <initializer_list>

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
  /// The error is one line on stderr, "monoalt: error: ..." naming `what` (a file or key), the
  /// exit code is `exit_code` (1 runtime failure, 2 bad usage or configuration), and stdout holds
  /// no error or warning.
  static void expectOneLineError(const CommandResult& r, const std::string& what, int exit_code) {
    EXPECT_EQ(r.exit_code, exit_code) << r.output;
    std::size_t error_lines = 0;
    bool named = false;
    for (const std::string& line : splitLines(r.err)) {
      if (line.find("error") == std::string::npos) continue;
      ++error_lines;
      EXPECT_EQ(line.rfind("monoalt: error: ", 0), 0U) << "not in the error format: " << line;
      named = named || line.find(what) != std::string::npos;
    }
    EXPECT_EQ(error_lines, 1U) << r.err;
    EXPECT_TRUE(named) << "no error line on stderr names " << what << ":\n" << r.err;
    expectNoDiagnosticsOnStdout(r);
  }
  /// A line "monoalt: warning: ..." on stderr contains every one of `parts`.
  static bool hasWarning(const CommandResult& r, std::initializer_list<std::string> parts) {
    for (const std::string& line : splitLines(r.err)) {
      if (line.rfind("monoalt: warning: ", 0) != 0) continue;
      bool all = true;
      for (const auto& p : parts) all = all && line.find(p) != std::string::npos;
      if (all) return true;
    }
    return false;
  }
  static void expectNoDiagnosticsOnStdout(const CommandResult& r) {
    for (const std::string& line : splitLines(r.out)) {
      EXPECT_EQ(line.find("error"), std::string::npos) << "an error on stdout: " << line;
      EXPECT_EQ(line.find("warning"), std::string::npos) << "a warning on stdout: " << line;
    }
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
    expectOneLineError(replay(b), f, 1);
  }
  expectOneLineError(replay(root_ + "/no_such_bundle"), "no_such_bundle", 1);
}

TEST_F(BadInput, VideoThatEndsEarlyKeepsTheFramesBefore) {
  const std::string b = copyBundle("truncated");
  const auto size = fs::file_size(b + "/down.mkv");
  fs::resize_file(b + "/down.mkv", size / 2);
  const CommandResult r = replay(b);
  expectOneLineError(r, "down.mkv", 1);
  // The summary of what was replayed is still the result, on stdout.
  EXPECT_NE(r.out.find("valid altitude"), std::string::npos) << r.out;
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
    expectOneLineError(replay(b), "down.csv", 1);
  }
  {
    const std::string b = copyBundle("csv_short");
    std::string csv = readFile(b + "/down.csv");
    csv = csv.substr(0, csv.rfind('\n', csv.size() - 2) + 1);  // drop the last row
    writeFile(b + "/down.csv", csv);
    expectOneLineError(replay(b), "down.csv", 1);
  }
  {
    const std::string b = copyBundle("csv_backwards");
    writeFile(b + "/down.csv", "frame,utc\n0,100.0\n1,99.0\n");
    expectOneLineError(replay(b), "down.csv:3", 1);
  }
}

TEST_F(BadInput, NmeaGarbageIsCountedAndNoAltitudeIsInvented) {
  const std::string b = copyBundle("nmea_garbage");
  writeFile(b + "/gps.nmea", "this is not NMEA\n$GPRMC,garbage*00\n\x01\x02\x03\xff\n$GPGGA,123519,4807.038,N*47\n");
  const CommandResult r = replay(b);
  EXPECT_EQ(r.exit_code, 0) << r.output;  // the video is fine: replay runs, with a warning
  EXPECT_TRUE(hasWarning(r, {"gps.nmea", "4 bad sentences skipped"})) << r.err;
  EXPECT_NE(r.out.find("4 rejected"), std::string::npos) << r.out;  // and the summary counts them
  expectNoDiagnosticsOnStdout(r);
  const auto alt = readCsvColumns(b + "-out/altitude.csv");
  for (double v : alt.at("valid")) EXPECT_EQ(v, 0.0);
  // Without altitude the pitch output stays neutral (failsafe), whatever the mode.
  const auto ctl = readCsvColumns(b + "-out/control.csv");
  for (double v : ctl.at("pitch_v")) EXPECT_EQ(v, 2.5);
}

TEST_F(BadInput, ConfigWithWrongTypeOrRangeNamesTheKey) {
  const std::string b = copyBundle("config");
  writeFile(b + "/bad_type.yaml", "down:\n  sobel_threshold: lots\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_type.yaml'"), "down.sobel_threshold", 2);
  writeFile(b + "/bad_range.yaml", "gps:\n  max_age_s: -3\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_range.yaml'"), "gps.max_age_s", 2);
  writeFile(b + "/bad_yaml.yaml", "down: [unclosed\n");
  expectOneLineError(replay(b, "--config '" + b + "/bad_yaml.yaml'"), "bad_yaml.yaml", 2);
  expectOneLineError(replay(b, "--set down.field=middle"), "down.field", 2);
  expectOneLineError(replay(b, "--config '" + b + "/does_not_exist.yaml'"), "does_not_exist.yaml", 2);
}

TEST_F(BadInput, UnknownKeyIsAWarningNotAnError) {
  const std::string b = copyBundle("unknown_key");
  writeFile(b + "/extra.yaml", "down:\n  sobel_treshold: 100\n");
  const CommandResult r = replay(b, "--config '" + b + "/extra.yaml'");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  // --quiet hides progress, never a warning.
  EXPECT_TRUE(hasWarning(r, {"extra.yaml", "unknown key 'down.sobel_treshold'"})) << r.err;
  expectNoDiagnosticsOnStdout(r);
}

// On the command line a misspelt key is meant to act: an error (exit 2), not a run without it.
TEST_F(BadInput, UnknownSetKeyIsABadUsageError) {
  const std::string b = copyBundle("unknown_set_key");
  const CommandResult r = replay(b, "--set down.sobel_treshold=100");
  expectOneLineError(r, "down.sobel_treshold", 2);
  EXPECT_TRUE(r.out.empty()) << r.out;
  EXPECT_FALSE(fs::exists(b + "-out/altitude.csv"));
  const CommandResult d = runMonoalt("run --headless --set dac.knd=csv");
  expectOneLineError(d, "dac.knd", 2);
}

TEST_F(BadInput, BadCommandLineOptionIsABadUsageError) {
  const std::string b = copyBundle("bad_option");
  expectOneLineError(replay(b, "--no-such-option"), "--no-such-option", 2);
  expectOneLineError(replay(b, "--mode sideways"), "sideways", 2);
  expectOneLineError(runMonoalt("simulate --out '" + root_ + "/x' --duration 1"), "--texture", 2);
  expectOneLineError(runMonoalt("frobnicate"), "frobnicate", 2);
  // A photograph that is not there: monoalt's one line, not OpenCV's warning before it.
  const CommandResult photo =
      runMonoalt("simulate --texture '" + root_ + "/no.jpg' --out '" + root_ + "/x' --duration 1");
  expectOneLineError(photo, "no.jpg: cannot read image", 1);
  EXPECT_EQ(std::count(photo.err.begin(), photo.err.end(), '\n'), 1) << photo.err;
}

TEST_F(BadInput, EveryHelpDocumentsTheExitCodes) {
  for (const char* cmd : {"", "simulate ", "replay ", "run ", "ctl ", "import "}) {
    const CommandResult r = runMonoalt(std::string(cmd) + "--help");
    EXPECT_EQ(r.exit_code, 0) << cmd << r.output;
    EXPECT_NE(r.out.find("Exit codes: 0 ok; 1 runtime failure; 2 bad usage or configuration"), std::string::npos)
        << "monoalt " << cmd << "--help:\n" << r.out;
  }
}

// Results on stdout, progress on stderr: simulate has no result, so its stdout stays empty.
TEST_F(BadInput, ProgressGoesToStderrAndQuietHidesIt) {
  const std::string tex = dataPath("textures/aerial_island_town_1.jpg");
  const CommandResult loud = runMonoalt("simulate --texture '" + tex + "' --out '" + root_ + "/loud' --duration 0.5");
  ASSERT_EQ(loud.exit_code, 0) << loud.output;
  EXPECT_TRUE(loud.out.empty()) << loud.out;
  EXPECT_NE(loud.err.find("monoalt: simulate: frame 15/15"), std::string::npos) << loud.err;
  EXPECT_NE(loud.err.find("monoalt: wrote "), std::string::npos) << loud.err;
  const CommandResult quiet =
      runMonoalt("simulate --quiet --texture '" + tex + "' --out '" + root_ + "/quiet' --duration 0.5");
  ASSERT_EQ(quiet.exit_code, 0) << quiet.output;
  EXPECT_TRUE(quiet.out.empty()) << quiet.out;
  EXPECT_TRUE(quiet.err.empty()) << quiet.err;
  // Replay: the summary alone on stdout.
  const CommandResult r = replay(copyBundle("summary"));
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_EQ(r.out.rfind("frames            ", 0), 0U) << r.out;
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST_F(BadInput, CorruptTruthIsWarnedAboutNeverFatal) {
  const std::string b = copyBundle("bad_truth");
  writeFile(b + "/truth.csv", "frame,utc\n0,1,2,3\n");
  const CommandResult r = replay(b);
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(hasWarning(r, {"truth.csv"})) << r.err;
  expectNoDiagnosticsOnStdout(r);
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
  expectOneLineError(s, "libmonoalt_cvgui.so", 1);
}

}  // namespace
}  // namespace monoalt::test
