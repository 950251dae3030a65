// FrameSource: one small interface per camera stream; backends are a video file with its frames
// CSV (replay, file-backed live runs) and a V4L2 device (open_frame_source.hpp picks one).
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/core/frame.hpp"

namespace monoalt::capture {

/// A capture problem; what() is one line naming the file or device.
class CaptureError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// What a capture card delivers: 8UC2 YUYV (colour, the forward camera's sky test needs it) or
/// 8UC1 grey.
enum class PixelFormat { yuyv, grey };

class FrameSource {
public:
  virtual ~FrameSource() = default;
  /// Next frame, or false at the regular end of the stream. Throws CaptureError on a fault.
  virtual bool next(core::Frame& frame) = 0;
  /// A short description for logs, e.g. "file:FLIGHT/down.mkv".
  [[nodiscard]] virtual std::string describe() const = 0;
};

/// Reads a frames CSV (header "frame,utc"): frame numbers 0, 1, 2... in order, times strictly
/// increasing. Throws CaptureError "<path>:<line>: <what>".
std::vector<double> readFramesCsv(const std::string& path);
/// The same for the CSV text itself; `path` names it in the errors.
std::vector<double> parseFramesCsv(std::string_view text, const std::string& path);

/// How a VideoFileSource hands out its frames.
struct VideoReadOptions {
  /// false: 8UC3 BGR, the pixels cv::VideoCapture (FFmpeg backend) gives for the file.
  /// true: 8UC1, exactly the luma the pipeline takes from those BGR pixels (BT.601,
  /// cv::COLOR_BGR2GRAY), computed on the decoding thread; a grey video's own samples.
  bool luma = false;
  /// FFmpeg decoder threads; 0: one per core (at most 16), as cv::VideoCapture. The pixels do not
  /// depend on it.
  int decoder_threads = 0;
};

/// Plays a video file with its frames CSV. The video and CSV must agree frame for frame:
/// a video that ends early or runs on past the CSV is a CaptureError naming both files. An empty
/// CSV path reads the video alone: every frame it holds, utc_s NaN, frameCount() 0.
/// Frames come from a small pool of buffers reused once the caller has let go of them.
class VideoFileSource final : public FrameSource {
public:
  VideoFileSource(const std::string& video_path, const std::string& frames_csv_path,
                  const VideoReadOptions& options = {});
  ~VideoFileSource() override;
  bool next(core::Frame& frame) override;
  [[nodiscard]] std::string describe() const override;
  [[nodiscard]] std::size_t frameCount() const { return utc_.size(); }
  [[nodiscard]] const std::vector<double>& frameTimes() const { return utc_; }  ///< from the frames CSV

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string video_path_;
  std::string csv_path_;
  std::vector<double> utc_;
  int next_index_ = 0;
};

}  // namespace monoalt::capture
