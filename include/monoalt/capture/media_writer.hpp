// Video and image files written with FFmpeg directly (FFV1, FFVHuff, H.264, MJPEG in Matroska; PNG): what
// cv::VideoWriter and cv::imwrite did, without mapping OpenCV's videoio and imgcodecs and the
// hundreds of libraries they pull in (docs/performance_history.md, issue 5).
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace monoalt::capture {

/// A file that cannot be written; what() is one line naming the file.
class MediaWriteError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

enum class VideoCodec {
  ffv1,     ///< lossless: 8UC1 frames are stored as gray8, BGR frames as bgr0, sample for sample
  ffvhuff,  ///< lossless (FFmpeg's HuffYUV): gray8 (median prediction) or rgb24, adaptive tables
  h264,     ///< libx264, CRF 23, yuv420p (cv::VideoWriter's 'avc1' settings)
  mjpeg,    ///< yuvj420p at 6 bits per pixel per second (cv::VideoWriter's 'MJPG' settings)
};

/// "FFV1", "FFVHuff", "H.264", "MJPEG": for messages.
const char* videoCodecName(VideoCodec codec);

/// A Matroska video file (the container follows the name, as with cv::VideoWriter) written frame
/// by frame. The encoder settings are those cv::VideoWriter (FFmpeg backend) used, so that files
/// decode as before: the same time base for `fps`, an odd width or height truncated to even, BGR
/// converted to the codec's YUV by swscale's bicubic path, the encoder's own thread defaults.
class VideoFileWriter {
public:
  /// Creates `path` for frames of `size`: 8UC3 BGR when `colour`, else 8UC1. Throws
  /// MediaWriteError naming the file (no encoder for the codec, a bad size or rate, cannot create).
  VideoFileWriter(const std::string& path, VideoCodec codec, double fps, cv::Size size, bool colour);
  /// Finishes the file if finish() was not called; a failure then is lost (call finish()).
  ~VideoFileWriter();
  VideoFileWriter(const VideoFileWriter&) = delete;
  VideoFileWriter& operator=(const VideoFileWriter&) = delete;
  VideoFileWriter(VideoFileWriter&&) noexcept;
  VideoFileWriter& operator=(VideoFileWriter&&) noexcept;

  /// Encodes one frame (its size and type as opened). Throws MediaWriteError naming the file.
  void write(const cv::Mat& image);
  /// Hands what the muxer holds (its open Matroska cluster) to the file, so that every frame
  /// written so far survives a kill of the process: a recording flushes after each frame, before
  /// its frames CSV row. Throws MediaWriteError naming the file.
  void flush();
  /// Flushes the encoder and writes the trailer; later calls do nothing. Throws MediaWriteError.
  void finish();
  [[nodiscard]] const std::string& path() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// How hard a PNG is compressed: the defaults make the smallest file (for embedding in a page).
struct PngOptions {
  int compression_level = 6;  ///< zlib's, 0-9 (9: 4 % smaller, twice the time)
  bool predict = true;        ///< per-row filter chosen by the encoder ("mixed"); false: none
};

/// An 8UC3 BGR or 8UC1 image as the bytes of a PNG file (lossless). Throws MediaWriteError naming
/// `what`.
std::vector<std::uint8_t> encodePng(const cv::Mat& image, const std::string& what, PngOptions options = {});

/// Writes an 8UC3 BGR or 8UC1 image as a PNG (lossless: the file decodes to exactly `image`).
/// Throws MediaWriteError naming the file.
void writePng(const std::string& path, const cv::Mat& image);

}  // namespace monoalt::capture
