// Any FFmpeg-readable recording (MJPEG AVI from a capture card's software, `ffmpeg -f v4l2`
// captures, MP4 from a DVR) read picture by picture with its container timestamps: what
// `monoalt import` turns into a flight bundle.
#pragma once

#include <memory>
#include <string>

#include <opencv2/core.hpp>

#include "monoalt/capture/field_order.hpp"

namespace monoalt::capture {

class RecordingReader {
public:
  /// Opens `path`. Throws CaptureError naming it (missing, not a video FFmpeg reads).
  explicit RecordingReader(const std::string& path);
  ~RecordingReader();
  RecordingReader(const RecordingReader&) = delete;
  RecordingReader& operator=(const RecordingReader&) = delete;

  /// The next picture as 8UC3 BGR (the pixels replay would take from this file; a view valid
  /// until the next call) and its presentation time in seconds (NaN when the file gives none).
  /// False at the end.
  bool next(cv::Mat& bgr, double& pts_s);

  [[nodiscard]] const std::string& path() const { return path_; }
  [[nodiscard]] cv::Size size() const;
  [[nodiscard]] double nominalRate_fps() const;  ///< NaN when the file does not say
  [[nodiscard]] double duration_s() const;       ///< NaN when the file does not say
  [[nodiscard]] std::string creationTime() const;  ///< the "creation_time" tag as written, or ""
  [[nodiscard]] VideoFieldOrder declaredFieldOrder() const;
  [[nodiscard]] std::string codecName() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string path_;
};

}  // namespace monoalt::capture
