// Capture backends: V4L2 error paths on a machine without capture cards (a clear message naming
// the device), real-time playback of a recorded flight at its recorded rate, and the factory that
// picks one from a CaptureConfig.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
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

// --from-bundle with gpsfake: the clock waits for the first fix, steps forward to a fix ahead,
// slows for one behind (never back), and runs on by itself when they stop.
TEST(PlaybackClock, LedByTheGpsItHoldsUntilTheFirstFixThenFollowsTheFixes) {
  using Followed = PlaybackClock::Followed;
  using SteadyClock = std::chrono::steady_clock;
  constexpr double kStart = 1000.0, kEnd = 1100.0;
  constexpr double kTol_s = 0.002;  // the clock is read a few microseconds after the elapsed time
  auto since = [](SteadyClock::time_point t0) {
    return std::chrono::duration<double>(SteadyClock::now() - t0).count();
  };
  {
    SCOPED_TRACE("the GPS starts after the frames' first time");
    PlaybackClock c(kStart, PlaybackClock::Start::at_first_fix, kEnd);
    EXPECT_FALSE(c.started());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    EXPECT_EQ(c.nowUtc(), kStart);  // held
    EXPECT_FALSE(c.startedAt().has_value());
    auto t0 = SteadyClock::now();
    EXPECT_EQ(c.follow(kStart + 5.0), Followed::started);
    EXPECT_TRUE(c.started());
    EXPECT_EQ(c.passedOverUntilUtc(), kStart + 5.0);  // the frames before the first fix never play
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_NEAR(c.nowUtc(), kStart + 5.0 + since(t0), kTol_s);
    // A fix a little ahead: followed, nothing passed over.
    const double ahead = c.nowUtc() + 0.1;
    t0 = SteadyClock::now();
    EXPECT_EQ(c.follow(ahead), Followed::stepped);
    EXPECT_NEAR(c.nowUtc(), ahead + since(t0), kTol_s);
    EXPECT_EQ(c.passedOverUntilUtc(), kStart + 5.0);
    // A fix half a second behind: the clock slows to kMinRate for kSlew_s, then runs at 1 again.
    const double behind = c.nowUtc();
    t0 = SteadyClock::now();
    EXPECT_EQ(c.follow(behind - 0.5), Followed::slowed);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    double dt = since(t0);
    EXPECT_NEAR(c.nowUtc(), behind + PlaybackClock::kMinRate * dt, kTol_s);
    std::this_thread::sleep_for(std::chrono::milliseconds(1000));
    dt = since(t0);
    EXPECT_NEAR(c.nowUtc(), behind + PlaybackClock::kMinRate * PlaybackClock::kSlew_s + (dt - PlaybackClock::kSlew_s),
                kTol_s);
    // Far ahead (the GPS back after a gap): the frames between are passed over.
    EXPECT_EQ(c.follow(kStart + 8.0), Followed::stepped);
    EXPECT_EQ(c.passedOverUntilUtc(), kStart + 8.0);
    EXPECT_EQ(c.follow(kEnd + 1.0), Followed::outside);
    EXPECT_EQ(c.follow(kStart - PlaybackClock::kMaxLead_s - 1.0), Followed::outside);
    // No more fixes: it runs on at the steady rate.
    t0 = SteadyClock::now();
    const double last = c.nowUtc();
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_NEAR(c.nowUtc(), last + since(t0), kTol_s);
  }
  {
    SCOPED_TRACE("the GPS's log begins before the frames");
    PlaybackClock c(kStart, PlaybackClock::Start::at_first_fix, kEnd);
    const auto t0 = SteadyClock::now();
    EXPECT_EQ(c.follow(kStart - 0.2), Followed::started);
    EXPECT_FALSE(c.started());  // holds at the first frame until the GPS reaches it
    EXPECT_EQ(c.nowUtc(), kStart);
    EXPECT_EQ(c.passedOverUntilUtc(), kStart);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    EXPECT_EQ(c.follow(kStart - 0.1), Followed::slowed);  // still before it: still held
    EXPECT_EQ(c.nowUtc(), kStart);
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    EXPECT_TRUE(c.started());
    ASSERT_TRUE(c.startedAt().has_value());
    EXPECT_NEAR(std::chrono::duration<double>(*c.startedAt() - t0).count(), 0.2, 0.01);
    EXPECT_NEAR(c.nowUtc(), kStart + since(*c.startedAt()), kTol_s);
  }
  {
    SCOPED_TRACE("a fixed clock");
    PlaybackClock c(kStart);
    EXPECT_TRUE(c.started());
    EXPECT_EQ(c.follow(kStart + 10.0), Followed::fixed);
    EXPECT_LT(c.nowUtc(), kStart + 1.0);
  }
}

TEST(RealtimeFileSource, OnAGpsLedClockNoFrameComesBeforeTheFirstFixThenItsFramesOn) {
  const std::string video = test::dataPath("sample_flight/down.mkv");
  const std::string csv = test::dataPath("sample_flight/down.csv");
  const std::vector<double> utc = readFramesCsv(csv);
  ASSERT_GT(utc.size(), 40U);
  std::stop_source stop;
  auto clock = std::make_shared<PlaybackClock>(utc.front(), PlaybackClock::Start::at_first_fix, utc.back());
  RealtimeFileSource source(video, csv, clock, stop.get_token());
  std::atomic<bool> got{false};
  core::Frame frame;
  std::jthread reader([&] { got = source.next(frame); });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));
  EXPECT_FALSE(got) << "a frame before any GPS fix";
  clock->follow(utc[30] - 0.001);  // the GPS is a second into the flight
  reader.join();
  ASSERT_TRUE(got);
  EXPECT_EQ(frame.utc_s, utc[30]);
  EXPECT_EQ(source.passedOver(), 30U);
  ASSERT_TRUE(source.next(frame));
  EXPECT_EQ(frame.utc_s, utc[31]);
}

// A source reopened after a fault starts at the present: the frames before play_from never come.
TEST(RealtimeFileSource, FramesBeforePlayFromArePassedOver) {
  const std::string csv = test::dataPath("sample_flight/down.csv");
  const std::vector<double> utc = readFramesCsv(csv);
  std::stop_source stop;
  auto clock = std::make_shared<PlaybackClock>(utc[45]);
  RealtimeFileSource source(test::dataPath("sample_flight/down.mkv"), csv, clock, stop.get_token(), utc[45] - 1e-4);
  core::Frame frame;
  ASSERT_TRUE(source.next(frame));
  EXPECT_EQ(frame.utc_s, utc[45]);
  EXPECT_EQ(source.passedOver(), 45U);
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
