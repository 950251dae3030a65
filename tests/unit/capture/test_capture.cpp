// Capture backends: V4L2 error paths on a machine without capture cards (a clear message naming
// the device), real-time playback of a recorded flight at its recorded rate, and the factory that
// picks one from a CaptureConfig.
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <thread>

#include "monoalt/capture/open_frame_source.hpp"
#include "monoalt/capture/realtime_source.hpp"
#include "monoalt/capture/v4l2_source.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::capture {
namespace {

std::string openError(const std::string& device) {
  V4l2Params p;
  p.device = device;
  try {
    V4l2Source source(p);
  } catch (const CaptureError& e) {
    return e.what();
  }
  return {};
}

void expectOneLineNaming(const std::string& what, const std::string& device) {
  ASSERT_FALSE(what.empty()) << device << " opened as a capture card";
  EXPECT_EQ(what.rfind(device + ": ", 0), 0U) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
}

TEST(V4l2Source, MissingDeviceSaysSo) {
  const std::string what = openError("/dev/video99");
  expectOneLineNaming(what, "/dev/video99");
  EXPECT_NE(what.find("no such capture device"), std::string::npos) << what;
}

TEST(V4l2Source, ACharacterDeviceThatIsNotV4l2IsRefused) {
  const std::string what = openError("/dev/null");
  expectOneLineNaming(what, "/dev/null");
  EXPECT_NE(what.find("not a V4L2 device"), std::string::npos) << what;
}

TEST(V4l2Source, ARegularFileIsRefused) {
  const std::string dir = test::scratchDir("v4l2_regular");
  const std::string path = test::writeFile(dir + "/video0", "not a device\n");
  const std::string what = openError(path);
  expectOneLineNaming(what, path);
  EXPECT_NE(what.find("not a V4L2 device"), std::string::npos) << what;
}

TEST(RealtimeFileSource, PlaysEveryFrameAtItsRecordedTimeWithItsRecordedUtc) {
  const std::string video = test::dataPath("sample_flight/down.mkv");
  const std::string csv = test::dataPath("sample_flight/down.csv");
  const std::vector<double> utc = readFramesCsv(csv);
  std::stop_source stop;
  auto clock = std::make_shared<PlaybackClock>(utc.front());
  const auto t0 = std::chrono::steady_clock::now();
  RealtimeFileSource source(video, csv, clock, stop.get_token());
  core::Frame frame;
  std::size_t n = 0;
  double worst_late_s = 0.0;
  while (source.next(frame)) {
    ASSERT_LT(n, utc.size());
    EXPECT_EQ(frame.index, static_cast<int>(n));
    EXPECT_EQ(frame.utc_s, utc[n]);  // kept exactly: live and replay share one time base
    const double played_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double due_s = utc[n] - utc.front();
    EXPECT_GE(played_s, due_s - 1e-3) << "frame " << n << " delivered early";
    worst_late_s = std::max(worst_late_s, played_s - due_s);
    ++n;
  }
  EXPECT_EQ(n, utc.size());
  // Late by more than a few frames means the pacing (or decoding) is broken, not the machine busy.
  EXPECT_LT(worst_late_s, 0.5);
}

TEST(RealtimeFileSource, StopsPromptlyWhenAskedEvenBeforeALongGap) {
  std::stop_source stop;
  // A clock an hour before the recording: the first frame is an hour away.
  const std::vector<double> utc = readFramesCsv(test::dataPath("sample_flight/down.csv"));
  auto clock = std::make_shared<PlaybackClock>(utc.front() - 3600.0);
  RealtimeFileSource source(test::dataPath("sample_flight/down.mkv"), test::dataPath("sample_flight/down.csv"), clock,
                            stop.get_token());
  std::jthread stopper([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    stop.request_stop();
  });
  const auto t0 = std::chrono::steady_clock::now();
  core::Frame frame;
  EXPECT_FALSE(source.next(frame));
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
}

TEST(RealtimeFileSource, AMissingVideoNamesTheFile) {
  std::stop_source stop;
  try {
    RealtimeFileSource source("/nonexistent/down.mkv", test::dataPath("sample_flight/down.csv"),
                              std::make_shared<PlaybackClock>(0.0), stop.get_token());
    FAIL() << "expected CaptureError";
  } catch (const CaptureError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/down.mkv"), std::string::npos) << e.what();
  }
}

std::string factoryError(const CaptureConfig& config, std::shared_ptr<const PlaybackClock> clock = nullptr) {
  try {
    (void)openFrameSource(config, std::move(clock));
  } catch (const CaptureError& e) {
    return e.what();
  }
  return {};
}

TEST(OpenFrameSource, AV4l2ConfigOpensTheCardItNames) {
  CaptureConfig c;
  c.device = "/dev/video99";
  c.pixel_format = PixelFormat::grey;
  const std::string what = factoryError(c);
  expectOneLineNaming(what, "/dev/video99");
  EXPECT_NE(what.find("no such capture device"), std::string::npos) << what;
}

TEST(OpenFrameSource, AFileConfigPlaysTheVideoOnTheClockWithItsRecordedUtc) {
  CaptureConfig c;
  c.kind = SourceKind::file;
  c.device = "/dev/video99";  // not used by a file source
  c.video = test::dataPath("sample_flight/down.mkv");
  c.frames_csv = test::dataPath("sample_flight/down.csv");
  const std::vector<double> utc = readFramesCsv(c.frames_csv);
  std::stop_source stop;
  auto source = openFrameSource(c, std::make_shared<PlaybackClock>(utc.back()), stop.get_token());
  EXPECT_EQ(source->describe(), "file:" + c.video + " (real time)");
  core::Frame frame;
  ASSERT_TRUE(source->next(frame));
  EXPECT_EQ(frame.index, 0);
  EXPECT_EQ(frame.utc_s, utc.front());
  stop.request_stop();  // the clock is past every frame; stopping ends the stream at once
  EXPECT_FALSE(source->next(frame));
}

TEST(OpenFrameSource, AFileWithoutAClockOrAMissingVideoIsOneLineNamingIt) {
  CaptureConfig c;
  c.kind = SourceKind::file;
  c.video = "/nonexistent/down.mkv";
  c.frames_csv = test::dataPath("sample_flight/down.csv");
  std::string what = factoryError(c);
  EXPECT_NE(what.find("/nonexistent/down.mkv"), std::string::npos) << what;
  EXPECT_NE(what.find("playback clock"), std::string::npos) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
  what = factoryError(c, std::make_shared<PlaybackClock>(0.0));
  EXPECT_NE(what.find("/nonexistent/down.mkv"), std::string::npos) << what;
  EXPECT_EQ(what.find('\n'), std::string::npos) << what;
}

TEST(OpenFrameSource, NoneOpensNothing) {
  CaptureConfig c;
  c.kind = SourceKind::none;
  EXPECT_NE(factoryError(c).find("none"), std::string::npos);
}

}  // namespace
}  // namespace monoalt::capture
