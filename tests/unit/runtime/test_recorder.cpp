// The session recorder: a flight bundle replay can read, and what the daemon computed from it
// (live/altitude.csv, live/skyline.csv) in replay's own columns.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "monoalt/runtime/recorder.hpp"
#include "monoalt/runtime/telemetry.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::runtime {
namespace {

namespace fs = std::filesystem;

std::string recordingDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  return test::scratchDir(std::string("runtime_recorder/") + info->name()) + "/rec";
}

altitude::AltitudeSample sample(double utc_s, double altitude_m) {
  altitude::AltitudeSample s;
  s.utc_s = utc_s;
  s.valid = true;
  s.direction_deg = 90.0;
  s.feature_blocks = 140;
  s.trusted_blocks = 120;
  s.direction_blocks = 110;
  s.disparity_px = 12.5;
  s.speed_mps = 12.0;
  s.baseline_m = 0.2;
  s.altitude_raw_m = altitude_m;
  s.altitude_m = altitude_m;
  s.height_m = altitude_m;
  return s;
}

TEST(Recorder, WritesWhatTheDaemonComputedInReplaysColumnsOneRowPerResult) {
  const std::string dir = recordingDir();
  const altitude::AltitudeSample invalid;  // frame 0 has no pair
  const altitude::AltitudeSample a = sample(1780000000.0334, 30.125), b = sample(1780000000.0667, 29.5);
  {
    Recorder rec(dir, "down:\n  width: 640\n");
    rec.pushAltitude(0, invalid);
    rec.pushAltitude(1, a);
    rec.pushAltitude(2, b);
    // Nothing from the forward camera: no skyline file.
    EXPECT_FALSE(fs::exists(dir + "/live/skyline.csv"));
    SkylineSample sky;
    sky.frame = 0;
    sky.utc_s = 1780000000.0;
    sky.result.valid = true;
    sky.result.roll_deg = -3.25;
    sky.result.horizon_offset_px = 4.0;
    sky.result.confidence = 0.75;
    rec.pushSkyline(sky);
    rec.close();
    rec.pushAltitude(3, a);  // after close: ignored, not a crash
    EXPECT_EQ(rec.error(), "");
    EXPECT_EQ(test::readFile(dir + "/live/skyline.csv"),
              std::string(kSkylineHeader) + "\n" + skylineRow(sky) + "\n");
  }
  EXPECT_EQ(test::readFile(dir + "/live/altitude.csv"), std::string(kAltitudeHeader) + "\n" + altitudeRow(0, invalid) +
                                                             "\n" + altitudeRow(1, a) + "\n" + altitudeRow(2, b) + "\n");
  const auto columns = test::readCsvColumns(dir + "/live/altitude.csv");
  ASSERT_EQ(columns.at("altitude_m").size(), 3U);
  EXPECT_DOUBLE_EQ(columns.at("altitude_m")[1], 30.125);
  EXPECT_DOUBLE_EQ(columns.at("frame")[2], 2.0);
  EXPECT_TRUE(fs::exists(dir + "/gps.nmea"));
  EXPECT_TRUE(fs::exists(dir + "/flight.yaml"));
}

TEST(Recorder, RefusesADirectoryThatAlreadyHoldsARecording) {
  const std::string dir = recordingDir();
  {
    Recorder rec(dir, "");
    core::Frame frame;
    frame.index = 0;
    frame.utc_s = 1780000000.0;
    frame.image = cv::Mat(48, 64, CV_8UC1, cv::Scalar(128));
    rec.pushFrame("down", frame, true);
    rec.close();
    EXPECT_EQ(rec.error(), "");
  }
  ASSERT_TRUE(fs::exists(dir + "/down.csv"));
  try {
    Recorder again(dir, "");
    FAIL() << "a second recording into " << dir << " was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()), dir + ": already holds a recording (down.csv); choose a new --record directory");
  }
}

}  // namespace
}  // namespace monoalt::runtime
