// The session recorder: a flight bundle replay can read, and what the daemon computed from it
// (live/altitude.csv, live/skyline.csv) in replay's own columns.
#include <gtest/gtest.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

#include <sys/resource.h>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "monoalt/capture/frame_source.hpp"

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
    session::SkylineSample sky;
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

// The service unit starts the daemon with `--record .../flights/{utc}`: each start its own
// directory, so a restart is not refused as a second recording into the first one's.
TEST(Recorder, UtcPlaceholderInTheRecordDirBecomesTheStartTime) {
  EXPECT_EQ(expandRecordDir("/var/lib/monoalt/flights/{utc}", 1780000000.9), "/var/lib/monoalt/flights/20260528T202640Z");
  EXPECT_EQ(expandRecordDir("/f/{utc}", 1780000002.0), "/f/20260528T202642Z");
  EXPECT_EQ(expandRecordDir("a-{utc}/b-{utc}", 0.0), "a-19700101T000000Z/b-19700101T000000Z");
  EXPECT_EQ(expandRecordDir("/flights/latest", 1780000000.0), "/flights/latest");
  EXPECT_EQ(expandRecordDir("", 1780000000.0), "");
}

/// The frames replay gets from a recorded video: its reader, luma for the downward camera.
std::vector<cv::Mat> replayFrames(const std::string& dir, const std::string& stream, bool luma) {
  capture::VideoReadOptions options;
  options.luma = luma;
  capture::VideoFileSource source(dir + "/" + stream + ".mkv", dir + "/" + stream + ".csv", options);
  std::vector<cv::Mat> frames;
  for (core::Frame f; source.next(f);) frames.push_back(f.image.clone());
  return frames;
}

TEST(Recorder, DefaultCodecIsLosslessFfvhuffAndReplayReadsBackThePixelsTheDaemonSaw) {
  const std::string dir = recordingDir();
  // Camera-like frames (an aerial photograph) with full-range noise on the last rows, so that
  // every grey level and every colour step goes through the encoder.
  const cv::Mat& texture = test::aerialTexture("aerial_construction_roads_1.jpg", 0.5);
  cv::RNG rng(7);
  std::vector<cv::Mat> bgr;
  for (int k = 0; k < 12; ++k) {
    cv::Mat f = texture(cv::Rect(10 + 7 * k, 5 + 3 * k, 320, 240)).clone();
    rng.fill(f.rowRange(200, 240), cv::RNG::UNIFORM, 0, 256);
    bgr.push_back(f);
  }
  {
    Recorder rec(dir, "");  // the default codec, as `monoalt run --record` without record.codec
    for (int k = 0; k < static_cast<int>(bgr.size()); ++k) {
      core::Frame frame;
      frame.index = k;
      frame.utc_s = 1780000000.0 + k * 0.0334;
      frame.image = bgr[static_cast<std::size_t>(k)];
      rec.pushFrame("down", frame, true);
      rec.pushFrame("forward", frame, false);
    }
    rec.close();
    EXPECT_EQ(rec.error(), "");
    EXPECT_EQ(rec.dropped("down"), 0U);
    EXPECT_EQ(rec.dropped("forward"), 0U);
  }
  // Matroska names FFVHuff by its VfW four-character code.
  for (const char* stream : {"down", "forward"}) {
    EXPECT_NE(test::readFile(dir + "/" + stream + ".mkv").find("FFVH"), std::string::npos) << stream;
  }
  const std::vector<cv::Mat> down = replayFrames(dir, "down", true);
  const std::vector<cv::Mat> forward = replayFrames(dir, "forward", false);
  ASSERT_EQ(down.size(), bgr.size());
  ASSERT_EQ(forward.size(), bgr.size());
  for (std::size_t k = 0; k < bgr.size(); ++k) {
    cv::Mat luma;
    cv::cvtColor(bgr[k], luma, cv::COLOR_BGR2GRAY);  // what the downward pipeline takes
    ASSERT_EQ(down[k].type(), CV_8UC1);
    EXPECT_EQ(cv::norm(down[k], luma, cv::NORM_INF), 0.0) << "down frame " << k;
    ASSERT_EQ(forward[k].type(), CV_8UC3);
    EXPECT_EQ(cv::norm(forward[k], bgr[k], cv::NORM_INF), 0.0) << "forward frame " << k;
  }
}

// A full disk (here each file limited to 3 MB with RLIMIT_FSIZE: EFBIG, SIGXFSZ ignored): the
// first failed write stops the whole recording, kept as an error, the frames after it counted as
// not recorded; what was written is whole: every row of down.csv has its frame in down.mkv.
TEST(Recorder, AWriteErrorStopsTheRecordingWholeUpToIt) {
  const std::string dir = recordingDir();
  cv::Mat noise(480, 640, CV_8UC1);  // about 300 kB a frame in FFVHuff
  cv::RNG rng(3);
  rlimit saved{};
  ASSERT_EQ(getrlimit(RLIMIT_FSIZE, &saved), 0);
  const rlimit limited{3 << 20, saved.rlim_max};
  auto* const saved_xfsz = std::signal(SIGXFSZ, SIG_IGN);
  std::string error;
  std::uint64_t dropped = 0;
  constexpr int kFrames = 40;
  {
    Recorder rec(dir, "");
    ASSERT_EQ(setrlimit(RLIMIT_FSIZE, &limited), 0);
    for (int k = 0; k < kFrames; ++k) {
      core::Frame frame;
      frame.index = k;
      frame.utc_s = 1780000000.0 + k * 0.0334;
      rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
      frame.image = noise.clone();
      rec.pushFrame("down", frame, true);
      std::this_thread::sleep_for(std::chrono::milliseconds(10));  // the writer keeps up: drops are the error's
    }
    rec.close();
    error = rec.error();
    dropped = rec.dropped("down");
  }
  setrlimit(RLIMIT_FSIZE, &saved);
  std::signal(SIGXFSZ, saved_xfsz);
  EXPECT_NE(error.find(dir + "/down.mkv: cannot write: File too large"), std::string::npos) << error;
  const std::vector<cv::Mat> down = replayFrames(dir, "down", true);
  EXPECT_GT(down.size(), 3U);
  EXPECT_LT(down.size(), 12U);
  EXPECT_EQ(down.size() + dropped, static_cast<std::size_t>(kFrames) - 1) << "the failed frame is neither";
}

TEST(Recorder, RefusesALossyCodec) {
  const std::string dir = recordingDir();
  EXPECT_THROW(Recorder(dir, "", capture::VideoCodec::h264), std::invalid_argument);
  EXPECT_THROW(Recorder(dir, "", capture::VideoCodec::mjpeg), std::invalid_argument);
}

}  // namespace
}  // namespace monoalt::runtime
