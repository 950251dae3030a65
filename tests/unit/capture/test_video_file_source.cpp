// VideoFileSource decodes with FFmpeg directly: its frames must be, bit for bit, the ones
// cv::VideoCapture gives (what replays and daemon recordings were made with), and its luma
// frames the grey the pipeline takes from those, for every kind of video a bundle holds.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "monoalt/capture/frame_source.hpp"
#include "opencv_frames.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::capture {
namespace {

using monoalt::test::openCvFrames;

namespace fs = std::filesystem;

/// A frames CSV of `frames` rows next to a video.
std::string framesCsv(const std::string& path, int frames) {
  std::ofstream out(path);
  out << "frame,utc\n";
  for (int i = 0; i < frames; ++i) out << i << "," << 1000.0 + i / 30.0 << "\n";
  return path;
}

/// A short FFV1 video of the sample flight's first frames, in colour (bgr0) or grey (gray), as
/// the simulator and the daemon's recorder write them.
std::string ffv1Copy(const std::string& name, bool colour, int frames) {
  const std::string path = test::scratchDir("video_file_source_" + name) + "/" + name + ".mkv";
  cv::VideoCapture in(test::dataPath("sample_flight/down.mkv"), cv::CAP_FFMPEG);
  cv::VideoWriter out(path, cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'), 30.0, cv::Size(640, 480),
                      colour);
  EXPECT_TRUE(out.isOpened()) << path;
  cv::Mat f, g;
  for (int i = 0; i < frames && in.read(f); ++i) {
    if (colour) {
      out.write(f);
    } else {
      cv::cvtColor(f, g, cv::COLOR_BGR2GRAY);
      out.write(g);
    }
  }
  out.release();
  return path;
}

/// Reads the whole video through VideoFileSource; a CaptureError ends it and is returned.
std::vector<cv::Mat> sourceFrames(const std::string& video, const std::string& csv, const VideoReadOptions& options,
                                  std::string* error = nullptr) {
  VideoFileSource source(video, csv, options);
  std::vector<cv::Mat> frames;
  core::Frame f;
  try {
    while (source.next(f)) {
      EXPECT_EQ(f.index, static_cast<int>(frames.size()));
      frames.push_back(f.image.clone());
    }
  } catch (const CaptureError& e) {
    if (error != nullptr) *error = e.what();
  }
  return frames;
}

void expectSameFrames(const std::vector<cv::Mat>& got, const std::vector<cv::Mat>& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size()) << what;
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].type(), want[i].type()) << what << " frame " << i;
    ASSERT_EQ(got[i].size(), want[i].size()) << what << " frame " << i;
    ASSERT_EQ(cv::norm(got[i], want[i], cv::NORM_INF), 0.0) << what << " frame " << i << " differs";
  }
}

/// The grey the downward pipeline takes from a BGR frame (vision::extractField).
std::vector<cv::Mat> luma(const std::vector<cv::Mat>& bgr) {
  std::vector<cv::Mat> out(bgr.size());
  for (std::size_t i = 0; i < bgr.size(); ++i) cv::cvtColor(bgr[i], out[i], cv::COLOR_BGR2GRAY);
  return out;
}

void expectAsOpenCv(const std::string& video, const std::string& name, const std::string& what) {
  const std::vector<cv::Mat> want = openCvFrames(video);
  ASSERT_GE(want.size(), 10U) << what;
  const std::string csv = framesCsv(test::scratchDir("video_file_source_csv_" + name) + "/frames.csv",
                                    static_cast<int>(want.size()));
  for (int threads : {1, 0}) {
    const std::string t = what + ", " + std::to_string(threads) + " decoder threads";
    expectSameFrames(sourceFrames(video, csv, {false, threads}), want, t + ", BGR");
    expectSameFrames(sourceFrames(video, csv, {true, threads}), luma(want), t + ", luma");
  }
}

TEST(VideoFileSource, H264FramesAreExactlyOpenCvs) {
  expectAsOpenCv(test::dataPath("sample_flight/down.mkv"), "down", "H.264 yuv420p downward");
}

TEST(VideoFileSource, H264ForwardFramesAreExactlyOpenCvs) {
  expectAsOpenCv(test::dataPath("sample_flight/forward.mkv"), "forward", "H.264 yuv420p forward");
}

TEST(VideoFileSource, ColourFfv1FramesAreExactlyOpenCvs) {
  expectAsOpenCv(ffv1Copy("colour", true, 12), "colour", "FFV1 colour");
}

TEST(VideoFileSource, GreyFfv1FramesAreExactlyOpenCvs) {
  expectAsOpenCv(ffv1Copy("grey", false, 12), "grey", "FFV1 grey");
}

TEST(VideoFileSource, ATruncatedVideoGivesTheFramesOpenCvGivesThenNamesBothFiles) {
  const std::string video = test::scratchDir("video_file_source_truncated") + "/truncated.mkv";
  fs::copy_file(test::dataPath("sample_flight/down.mkv"), video, fs::copy_options::overwrite_existing);
  fs::resize_file(video, fs::file_size(video) / 3);
  const std::vector<cv::Mat> want = openCvFrames(video);
  ASSERT_GT(want.size(), 2U);
  const std::string csv = framesCsv(video + ".csv", static_cast<int>(want.size()) + 50);
  std::string error;
  expectSameFrames(sourceFrames(video, csv, {}, &error), want, "truncated H.264");
  EXPECT_NE(error.find(video + ": video ends at frame " + std::to_string(want.size())), std::string::npos) << error;
  EXPECT_NE(error.find(csv), std::string::npos) << error;
}

TEST(VideoFileSource, FramesKeptByTheCallerAreNeverOverwritten) {
  // The pool reuses a buffer only once nobody else holds it: frames kept stay as decoded.
  const std::string video = test::dataPath("sample_flight/down.mkv");
  const std::vector<cv::Mat> want = openCvFrames(video);
  const std::string csv =
      framesCsv(test::scratchDir("video_file_source_kept") + "/kept.csv", static_cast<int>(want.size()));
  VideoFileSource source(video, csv, {true, 1});
  std::vector<cv::Mat> kept;  // headers only, no copies
  core::Frame f;
  while (source.next(f)) kept.push_back(f.image);
  expectSameFrames(kept, luma(want), "kept luma frames");
}

TEST(VideoFileSource, AFileFfmpegCannotReadIsOneLineNamingIt) {
  const std::string dir = test::scratchDir("video_file_source_garbage");
  const std::string video = test::writeFile(dir + "/garbage.mkv", std::string(4096, 'x'));
  try {
    VideoFileSource source(video, framesCsv(dir + "/garbage.csv", 3));
    FAIL() << "garbage opened as a video";
  } catch (const CaptureError& e) {
    EXPECT_EQ(std::string(e.what()), video + ": cannot decode video (not a format FFmpeg reads?)");
  }
}

}  // namespace
}  // namespace monoalt::capture
