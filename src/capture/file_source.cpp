// File-backed frame source: FFmpeg decoding (the pixels cv::VideoCapture gives, without its
// per-frame allocation and copy) plus the frames CSV's timestamps.
#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>
#include <thread>
#include <utility>

#include <opencv2/imgproc.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libswscale/swscale.h>
}

#include "monoalt/capture/frame_source.hpp"
#include "ffmpeg_log.hpp"

namespace monoalt::capture {
namespace {

std::string trim(std::string s) {
  while (!s.empty() && (s.back() == '\r' || s.back() == ' ' || s.back() == '\t')) s.pop_back();
  std::size_t i = 0;
  while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
  return s.substr(i);
}

}  // namespace

std::vector<double> readFramesCsv(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw CaptureError(path + ": cannot read frames CSV");
  std::ostringstream text;
  text << file.rdbuf();  // a directory reads as empty: the "empty file" error below
  return parseFramesCsv(text.str(), path);
}

std::vector<double> parseFramesCsv(std::string_view text, const std::string& path) {
  std::istringstream in{std::string(text)};
  std::string line;
  std::size_t line_no = 0;
  if (!std::getline(in, line)) throw CaptureError(path + ":1: empty file, expected header \"frame,utc\"");
  ++line_no;
  if (trim(line) != "frame,utc") throw CaptureError(path + ":1: expected header \"frame,utc\", got \"" + trim(line) + "\"");
  std::vector<double> utc;
  while (std::getline(in, line)) {
    ++line_no;
    line = trim(line);
    if (line.empty()) continue;
    const std::string where = path + ":" + std::to_string(line_no) + ": ";
    const auto comma = line.find(',');
    if (comma == std::string::npos || line.find(',', comma + 1) != std::string::npos) {
      throw CaptureError(where + "expected two columns \"frame,utc\"");
    }
    long frame = -1;
    const std::string a = trim(line.substr(0, comma));
    const std::string b = trim(line.substr(comma + 1));
    auto [pa, ea] = std::from_chars(a.data(), a.data() + a.size(), frame);
    double t = 0.0;
    auto [pb, eb] = std::from_chars(b.data(), b.data() + b.size(), t);
    if (ea != std::errc() || pa != a.data() + a.size()) throw CaptureError(where + "bad frame number \"" + a + "\"");
    if (eb != std::errc() || pb != b.data() + b.size() || !std::isfinite(t)) {
      throw CaptureError(where + "bad utc \"" + b + "\"");
    }
    if (frame != static_cast<long>(utc.size())) {
      throw CaptureError(where + "frame " + std::to_string(frame) + " out of order, expected " +
                         std::to_string(utc.size()));
    }
    if (!utc.empty() && !(t > utc.back())) throw CaptureError(where + "time goes backwards or repeats");
    utc.push_back(t);
  }
  if (utc.empty()) throw CaptureError(path + ": no frames");
  return utc;
}

namespace {

// Frames handed out at once: the prefetch queue, the frame a consumer holds and one in flight.
// Beyond that a buffer is allocated, not reused, so a consumer that keeps frames is never wrong.
constexpr std::size_t kPoolSize = 12;
// Decode errors in a row before the stream counts as ended (as cv::VideoCapture does).
constexpr int kMaxDecodeErrors = 64;

/// A buffer of the pool that nobody but the pool holds, or a new one.
cv::Mat takeBuffer(std::vector<cv::Mat>& pool, int rows, int cols, int type) {
  for (const cv::Mat& m : pool) {
    if (m.rows != rows || m.cols != cols || m.type() != type) continue;
    // The pool's own reference is the only one: the consumer has let go (its release is an
    // atomic decrement, so this acquire sees all its reads of the pixels done).
    if (std::atomic_ref<int>(m.u->refcount).load(std::memory_order_acquire) == 1) return m;
  }
  cv::Mat m(rows, cols, type);
  if (pool.size() < kPoolSize) pool.push_back(m);
  return m;
}

/// Columns of a BGR buffer whose rows are a multiple of 32 bytes, as cv::VideoCapture's are.
int paddedBgrCols(int cols) { return (cols * 3 + 95) / 96 * 32; }

}  // namespace

struct VideoFileSource::Impl {
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVPacket* packet = nullptr;
  AVFrame* picture = nullptr;
  SwsContext* sws = nullptr;
  int stream = -1;
  bool draining = false;  // the demuxer is done; the decoder gives what it still holds
  bool ended = false;
  VideoReadOptions options;
  std::vector<cv::Mat> pool;
  cv::Mat bgr_scratch;    // luma from colour: the BGR frame the luma is taken from

  ~Impl() {
    sws_freeContext(sws);
    av_frame_free(&picture);
    av_packet_free(&packet);
    avcodec_free_context(&codec);
    avformat_close_input(&format);
  }

  /// Opens the file; false when FFmpeg cannot read it or it has no video stream.
  bool open(const std::string& path) {
    quietFfmpeg();
    if (avformat_open_input(&format, path.c_str(), nullptr, nullptr) < 0) return false;
    if (avformat_find_stream_info(format, nullptr) < 0) return false;
    stream = av_find_best_stream(format, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
    if (stream < 0) return false;
    const AVCodecParameters* par = format->streams[stream]->codecpar;
    const AVCodec* decoder = avcodec_find_decoder(par->codec_id);
    if (decoder == nullptr) return false;
    codec = avcodec_alloc_context3(decoder);
    if (codec == nullptr || avcodec_parameters_to_context(codec, par) < 0) return false;
    // 0: one thread per core, capped at 16, as cv::VideoCapture sets it (FFmpeg's own 0 is one more).
    const int cores = static_cast<int>(std::thread::hardware_concurrency());
    codec->thread_count = options.decoder_threads > 0 ? options.decoder_threads : std::clamp(cores, 1, 16);
    if (avcodec_open2(codec, decoder, nullptr) < 0) return false;
    packet = av_packet_alloc();
    picture = av_frame_alloc();
    return packet != nullptr && picture != nullptr;
  }

  /// Decodes the next picture into `picture`; false at the end (or where the file stops decoding).
  bool decode() {
    int errors = 0;
    while (!ended) {
      const int got = avcodec_receive_frame(codec, picture);
      if (got == 0) return true;
      if (got == AVERROR_EOF) break;
      if (got != AVERROR(EAGAIN)) {
        if (++errors > kMaxDecodeErrors) break;
        continue;
      }
      if (draining) break;
      const int read = av_read_frame(format, packet);
      if (read == AVERROR(EAGAIN)) continue;
      if (read < 0) {  // end of file, or a damaged one: what the decoder holds still comes out
        draining = true;
        avcodec_send_packet(codec, nullptr);
        continue;
      }
      if (packet->stream_index != stream) {
        av_packet_unref(packet);
        continue;
      }
      const int sent = avcodec_send_packet(codec, packet);
      av_packet_unref(packet);
      if (sent < 0 && sent != AVERROR(EAGAIN)) break;
    }
    ended = true;
    return false;
  }

  /// (width, height) the current picture is converted at: the coded size, as cv::VideoCapture does.
  [[nodiscard]] std::pair<int, int> codedSize() const {
    return {std::max(codec->coded_width, picture->width), std::max(codec->coded_height, picture->height)};
  }

  /// The picture as cv::VideoCapture converts it: SWS_BICUBIC to BGR24 at the coded size, into
  /// `out` (rows of a multiple of 32 bytes); returns the visible part. Null when swscale refuses.
  bool toBgr(cv::Mat& out, cv::Mat& visible) {
    const auto [coded_w, coded_h] = codedSize();
    sws = sws_getCachedContext(sws, coded_w, coded_h, static_cast<AVPixelFormat>(picture->format), coded_w, coded_h,
                               AV_PIX_FMT_BGR24, SWS_BICUBIC, nullptr, nullptr, nullptr);
    if (sws == nullptr) return false;
    const int cols = paddedBgrCols(coded_w);
    if (out.rows != coded_h || out.cols != cols || out.type() != CV_8UC3) out.create(coded_h, cols, CV_8UC3);
    std::uint8_t* dst[4] = {out.data, nullptr, nullptr, nullptr};
    const int dst_stride[4] = {static_cast<int>(out.step[0]), 0, 0, 0};
    sws_scale(sws, picture->data, picture->linesize, 0, picture->height, dst, dst_stride);
    const AVCodecParameters* par = format->streams[stream]->codecpar;
    visible = out(cv::Rect(0, 0, std::min(par->width, coded_w), std::min(par->height, coded_h)));
    return true;
  }

  /// The current picture as a frame image (see VideoReadOptions).
  bool convert(cv::Mat& image) {
    const AVCodecParameters* par = format->streams[stream]->codecpar;
    if (options.luma && picture->format == AV_PIX_FMT_GRAY8 && picture->width == par->width &&
        picture->height == par->height) {
      image = takeBuffer(pool, par->height, par->width, CV_8UC1);
      const cv::Mat y(par->height, par->width, CV_8UC1, picture->data[0], static_cast<std::size_t>(picture->linesize[0]));
      y.copyTo(image);
      return true;
    }
    if (options.luma) {
      cv::Mat bgr;
      if (!toBgr(bgr_scratch, bgr)) return false;
      image = takeBuffer(pool, bgr.rows, bgr.cols, CV_8UC1);
      cv::cvtColor(bgr, image, cv::COLOR_BGR2GRAY);
      return true;
    }
    const auto [coded_w, coded_h] = codedSize();
    cv::Mat buffer = takeBuffer(pool, coded_h, paddedBgrCols(coded_w), CV_8UC3);
    return toBgr(buffer, image);
  }
};

VideoFileSource::VideoFileSource(const std::string& video_path, const std::string& frames_csv_path,
                                 const VideoReadOptions& options)
    : impl_(std::make_unique<Impl>()), video_path_(video_path), csv_path_(frames_csv_path) {
  impl_->options = options;
  if (!frames_csv_path.empty()) utc_ = readFramesCsv(frames_csv_path);
  if (!std::ifstream(video_path)) throw CaptureError(video_path + ": cannot read video file");
  if (!impl_->open(video_path)) {
    throw CaptureError(video_path + ": cannot decode video (not a format FFmpeg reads?)");
  }
}

VideoFileSource::~VideoFileSource() = default;

bool VideoFileSource::next(core::Frame& frame) {
  cv::Mat img;
  const bool got = impl_->decode() && impl_->convert(img) && !img.empty();
  if (csv_path_.empty()) {  // the video alone: every frame it holds, without times
    if (!got) return false;
    frame.index = next_index_++;
    frame.utc_s = std::numeric_limits<double>::quiet_NaN();
    frame.image = std::move(img);
    return true;
  }
  const auto expected = static_cast<int>(utc_.size());
  if (!got) {
    if (next_index_ < expected) {
      throw CaptureError(video_path_ + ": video ends at frame " + std::to_string(next_index_) + " but " + csv_path_ +
                         " has " + std::to_string(expected) + " rows (truncated or corrupt video?)");
    }
    return false;
  }
  if (next_index_ >= expected) {
    throw CaptureError(video_path_ + ": video has more frames than the " + std::to_string(expected) + " rows of " +
                       csv_path_);
  }
  frame.index = next_index_;
  frame.utc_s = utc_[static_cast<std::size_t>(next_index_)];
  frame.image = std::move(img);
  ++next_index_;
  return true;
}

std::string VideoFileSource::describe() const { return "file:" + video_path_; }

}  // namespace monoalt::capture
