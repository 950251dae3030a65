// VideoFileWriter and writePng replace cv::VideoWriter and cv::imwrite: FFV1 and PNG files must
// decode to exactly the pixels given, and every codec to exactly what cv::VideoWriter's file of
// the same frames decodes to (the same encoder settings), so bundles and recordings are as before.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "monoalt/capture/frame_source.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "opencv_frames.hpp"
#include "support/process.hpp"
#include "support/test_data.hpp"

namespace monoalt::capture {
namespace {

using monoalt::test::openCvFrames;

constexpr double kFps = 30000.0 / 1001.0;

/// Frames of a real aerial photograph moving 9 px right and 6 px down a frame, BGR or grey.
std::vector<cv::Mat> flightFrames(int count, cv::Size size, bool colour) {
  const cv::Mat& texture = test::aerialTexture("aerial_construction_roads_1.jpg", 0.5);
  std::vector<cv::Mat> frames;
  for (int k = 0; k < count; ++k) {
    cv::Mat bgr = texture(cv::Rect(20 + 9 * k, 10 + 6 * k, size.width, size.height)).clone();
    if (colour) {
      frames.push_back(bgr);
    } else {
      cv::Mat grey;
      cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
      frames.push_back(grey);
    }
  }
  return frames;
}

/// What VideoFileSource gives back: the pipeline's reader (luma for a grey video).
std::vector<cv::Mat> monoaltFrames(const std::string& video, int count, bool luma) {
  const std::string csv = video + ".csv";
  std::ofstream out(csv);
  out << "frame,utc\n";
  for (int i = 0; i < count; ++i) out << i << "," << 1000.0 + i / kFps << "\n";
  out.close();
  VideoReadOptions options;
  options.luma = luma;
  VideoFileSource source(video, csv, options);
  std::vector<cv::Mat> frames;
  for (core::Frame f; source.next(f);) frames.push_back(f.image.clone());
  return frames;
}

std::string writeOurs(const std::string& path, VideoCodec codec, const std::vector<cv::Mat>& frames) {
  VideoFileWriter writer(path, codec, kFps, frames.front().size(), frames.front().channels() == 3);
  for (const cv::Mat& f : frames) writer.write(f);
  writer.finish();
  return path;
}

std::string writeOpenCv(const std::string& path, int fourcc, const std::vector<cv::Mat>& frames) {
  cv::VideoWriter writer(path, cv::CAP_FFMPEG, fourcc, kFps, frames.front().size(), frames.front().channels() == 3);
  EXPECT_TRUE(writer.isOpened()) << path;
  for (const cv::Mat& f : frames) writer.write(f);
  writer.release();
  return path;
}

double maxAbsDiff(const cv::Mat& a, const cv::Mat& b) { return cv::norm(a, b, cv::NORM_INF); }

double psnr(const cv::Mat& a, const cv::Mat& b) { return cv::PSNR(a, b); }

TEST(VideoFileWriter, Ffv1GreyDecodesToExactlyThePixelsWritten) {
  const std::string dir = test::scratchDir("media_writer_ffv1_grey");
  const std::vector<cv::Mat> frames = flightFrames(8, {640, 480}, false);
  const std::string path = writeOurs(dir + "/down.mkv", VideoCodec::ffv1, frames);
  const std::vector<cv::Mat> got = monoaltFrames(path, 8, true);
  ASSERT_EQ(got.size(), frames.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].type(), CV_8UC1);
    EXPECT_EQ(maxAbsDiff(got[i], frames[i]), 0.0) << "frame " << i;
  }
}

/// flightFrames with full-range noise over the bottom quarter: every value through the encoder.
std::vector<cv::Mat> noisyFlightFrames(int count, cv::Size size, bool colour) {
  std::vector<cv::Mat> frames = flightFrames(count, size, colour);
  cv::RNG rng(11);
  for (cv::Mat& f : frames) rng.fill(f.rowRange(size.height * 3 / 4, size.height), cv::RNG::UNIFORM, 0, 256);
  return frames;
}

TEST(VideoFileWriter, FfvhuffGreyAndColourDecodeToExactlyThePixelsWritten) {
  const std::string dir = test::scratchDir("media_writer_ffvhuff");
  for (const bool colour : {false, true}) {
    const std::vector<cv::Mat> frames = noisyFlightFrames(8, {640, 480}, colour);
    const std::string path = writeOurs(dir + (colour ? "/forward.mkv" : "/down.mkv"), VideoCodec::ffvhuff, frames);
    const std::vector<cv::Mat> got = monoaltFrames(path, 8, !colour);
    ASSERT_EQ(got.size(), frames.size()) << (colour ? "colour" : "grey");
    for (std::size_t i = 0; i < got.size(); ++i) {
      ASSERT_EQ(got[i].type(), colour ? CV_8UC3 : CV_8UC1);
      EXPECT_EQ(maxAbsDiff(got[i], frames[i]), 0.0) << (colour ? "colour" : "grey") << " frame " << i;
    }
  }
}

TEST(VideoFileWriter, Ffv1ColourDecodesToExactlyThePixelsWritten) {
  const std::string dir = test::scratchDir("media_writer_ffv1_bgr");
  const std::vector<cv::Mat> frames = flightFrames(6, {320, 240}, true);
  const std::string path = writeOurs(dir + "/forward.mkv", VideoCodec::ffv1, frames);
  const std::vector<cv::Mat> got = monoaltFrames(path, 6, false);
  ASSERT_EQ(got.size(), frames.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    ASSERT_EQ(got[i].type(), CV_8UC3);
    EXPECT_EQ(maxAbsDiff(got[i], frames[i]), 0.0) << "frame " << i;
  }
}

/// Each codec: our file decodes to the very pixels cv::VideoWriter's file of the same frames does.
struct CodecCase {
  VideoCodec codec;
  int fourcc;
  bool colour;
  double min_psnr_db;  ///< against the frames written (lossy codecs); 0: must be lossless
  int frames;          ///< H.264: enough for x264's frame threads to change the pictures (they did)
};

class SameAsOpenCv : public ::testing::TestWithParam<CodecCase> {};

TEST_P(SameAsOpenCv, DecodesToTheSamePixels) {
  const CodecCase c = GetParam();
  const std::string dir =
      test::scratchDir(std::string("media_writer_same_") + videoCodecName(c.codec) + (c.colour ? "_bgr" : "_grey"));
  const std::vector<cv::Mat> frames = flightFrames(c.frames, {640, 480}, c.colour);
  const std::vector<cv::Mat> ours = openCvFrames(writeOurs(dir + "/ours.mkv", c.codec, frames));
  const std::vector<cv::Mat> theirs = openCvFrames(writeOpenCv(dir + "/opencv.mkv", c.fourcc, frames));
  ASSERT_EQ(ours.size(), frames.size());
  ASSERT_EQ(theirs.size(), frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    ASSERT_EQ(ours[i].size(), theirs[i].size());
    EXPECT_EQ(maxAbsDiff(ours[i], theirs[i]), 0.0) << "frame " << i;
    cv::Mat written = frames[i];
    if (!c.colour) cv::cvtColor(frames[i], written, cv::COLOR_GRAY2BGR);
    if (c.min_psnr_db > 0.0) {
      EXPECT_GT(psnr(ours[i], written), c.min_psnr_db) << "frame " << i;
    } else if (c.colour) {
      EXPECT_EQ(maxAbsDiff(ours[i], written), 0.0) << "frame " << i;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Codecs, SameAsOpenCv,
                         ::testing::Values(CodecCase{VideoCodec::ffv1, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
                                                     true, 0.0, 20},
                                           CodecCase{VideoCodec::ffv1, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
                                                     false, 0.0, 20},
                                           CodecCase{VideoCodec::h264, cv::VideoWriter::fourcc('a', 'v', 'c', '1'),
                                                     true, 30.0, 90},
                                           CodecCase{VideoCodec::mjpeg, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'),
                                                     true, 30.0, 20}),
                         [](const ::testing::TestParamInfo<CodecCase>& p) {
                           const VideoCodec c = p.param.codec;
                           return std::string(c == VideoCodec::ffv1 ? "ffv1" : c == VideoCodec::h264 ? "h264" : "mjpeg") +
                                  (p.param.colour ? "_bgr" : "_grey");
                         });

TEST(VideoFileWriter, OddSizeIsTruncatedToEvenAsOpenCvDid) {
  const std::string dir = test::scratchDir("media_writer_odd");
  const std::vector<cv::Mat> frames = flightFrames(3, {321, 241}, true);
  const std::vector<cv::Mat> got = openCvFrames(writeOurs(dir + "/odd.mkv", VideoCodec::ffv1, frames));
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got[0].size(), cv::Size(320, 240));
  EXPECT_EQ(maxAbsDiff(got[0], frames[0](cv::Rect(0, 0, 320, 240))), 0.0);
}

TEST(VideoFileWriter, ErrorsNameTheFile) {
  const std::string dir = test::scratchDir("media_writer_errors");
  const std::string missing = dir + "/no/such/dir/down.mkv";
  try {
    VideoFileWriter w(missing, VideoCodec::ffv1, kFps, {64, 48}, false);
    FAIL() << "opened " << missing;
  } catch (const MediaWriteError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(missing + ": cannot create", 0), 0u) << e.what();
  }
  try {
    VideoFileWriter w(dir + "/rate.mkv", VideoCodec::ffv1, 0.0, {64, 48}, false);
    FAIL() << "opened at 0 frames/s";
  } catch (const MediaWriteError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/rate.mkv: "), std::string::npos) << e.what();
  }
  VideoFileWriter w(dir + "/size.mkv", VideoCodec::ffv1, kFps, {64, 48}, false);
  try {
    w.write(cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(0)));
    FAIL() << "wrote a colour frame into a grey video";
  } catch (const MediaWriteError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/size.mkv: frame 0 is 64x48 with 3 channels"), std::string::npos)
        << e.what();
  }
}

TEST(WritePng, DecodesToExactlyTheImage) {
  const std::string dir = test::scratchDir("media_writer_png");
  const cv::Mat bgr = flightFrames(1, {333, 201}, true).front();
  writePng(dir + "/bgr.png", bgr);
  const cv::Mat back = cv::imread(dir + "/bgr.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(maxAbsDiff(back, bgr), 0.0);
  const cv::Mat grey = flightFrames(1, {100, 80}, false).front();
  writePng(dir + "/grey.png", grey);
  const cv::Mat back_grey = cv::imread(dir + "/grey.png", cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back_grey.type(), CV_8UC1);
  EXPECT_EQ(maxAbsDiff(back_grey, grey), 0.0);
  try {
    writePng(dir + "/missing/x.png", grey);
    FAIL() << "wrote into a missing directory";
  } catch (const MediaWriteError& e) {
    EXPECT_EQ(std::string(e.what()).rfind(dir + "/missing/x.png: cannot create", 0), 0u) << e.what();
  }
}

TEST(EncodePng, InMemoryDecodesToExactlyTheImageAndTheFilterMakesItSmaller) {
  const cv::Mat bgr = flightFrames(1, {320, 240}, true).front();
  const std::vector<std::uint8_t> small = encodePng(bgr, "still");
  const std::vector<std::uint8_t> fast = encodePng(bgr, "still", PngOptions{1, false});
  const cv::Mat back = cv::imdecode(small, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(back.type(), CV_8UC3);
  EXPECT_EQ(maxAbsDiff(back, bgr), 0.0);
  EXPECT_EQ(maxAbsDiff(cv::imdecode(fast, cv::IMREAD_UNCHANGED), bgr), 0.0);
  EXPECT_LT(small.size(), fast.size());
  try {
    (void)encodePng(cv::Mat(4, 4, CV_32FC1, cv::Scalar::all(0)), "still");
    FAIL() << "encoded a float image";
  } catch (const MediaWriteError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("still: cannot write this image as PNG", 0), 0u) << e.what();
  }
}

}  // namespace
}  // namespace monoalt::capture
