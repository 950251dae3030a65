// One video file decoded with FFmpeg, picture after picture: what VideoFileSource plays and what
// `monoalt import` reads (with each picture's presentation time and the container's metadata).
#pragma once

#include <string>
#include <utility>

#include <opencv2/core.hpp>

#include "monoalt/capture/field_order.hpp"

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libswscale/swscale.h>
}

namespace monoalt::capture {

/// Columns of a BGR buffer whose rows are a multiple of 32 bytes, as cv::VideoCapture's are.
inline int paddedBgrCols(int cols) { return (cols * 3 + 95) / 96 * 32; }

class FfmpegDecoder {
public:
  FfmpegDecoder() = default;
  ~FfmpegDecoder();
  FfmpegDecoder(const FfmpegDecoder&) = delete;
  FfmpegDecoder& operator=(const FfmpegDecoder&) = delete;

  /// Opens the file with `threads` decoder threads (0: one per core, at most 16, as
  /// cv::VideoCapture); false when FFmpeg cannot read it or it has no video stream.
  bool open(const std::string& path, int threads);
  /// Decodes the next picture; false at the end (or where the file stops decoding).
  bool decode();
  /// The current picture as cv::VideoCapture converts it: SWS_BICUBIC to BGR24 at the coded
  /// size, into `out` (rows of a multiple of 32 bytes); `visible` is the picture's own size.
  /// False when swscale refuses.
  bool toBgr(cv::Mat& out, cv::Mat& visible);

  [[nodiscard]] const AVFrame& picture() const { return *picture_; }
  [[nodiscard]] const AVCodecParameters& parameters() const { return *format_->streams[stream_]->codecpar; }
  /// (width, height) the current picture is converted at: the coded size, as cv::VideoCapture does.
  [[nodiscard]] std::pair<int, int> codedSize() const;
  /// The current picture's presentation time in the stream's time base, in seconds (its best
  /// effort timestamp); NaN when the file gives none.
  [[nodiscard]] double pictureTime_s() const;
  /// The stream's nominal frame rate (frames per second); NaN when the file does not say.
  [[nodiscard]] double nominalRate_fps() const;
  /// The container's (else the stream's) "creation_time" tag, as written ("" when absent).
  [[nodiscard]] std::string creationTime() const;
  /// The field order the codec parameters declare (unknown when they do not).
  [[nodiscard]] VideoFieldOrder declaredFieldOrder() const;
  /// The container's duration in seconds; NaN when it does not say.
  [[nodiscard]] double duration_s() const;
  /// "mjpeg", "h264"...: the decoder's short name.
  [[nodiscard]] std::string codecName() const;

private:
  AVFormatContext* format_ = nullptr;
  AVCodecContext* codec_ = nullptr;
  AVPacket* packet_ = nullptr;
  AVFrame* picture_ = nullptr;
  SwsContext* sws_ = nullptr;
  int stream_ = -1;
  bool draining_ = false;  // the demuxer is done; the decoder gives what it still holds
  bool ended_ = false;
};

}  // namespace monoalt::capture
