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

#include "monoalt/capture/frame_source.hpp"
#include "ffmpeg_decoder.hpp"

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

}  // namespace

struct VideoFileSource::Impl {
  FfmpegDecoder decoder;
  VideoReadOptions options;
  std::vector<cv::Mat> pool;
  cv::Mat bgr_scratch;  // luma from colour: the BGR frame the luma is taken from

  /// The current picture as a frame image (see VideoReadOptions).
  bool convert(cv::Mat& image) {
    const AVCodecParameters& par = decoder.parameters();
    const AVFrame& picture = decoder.picture();
    if (options.luma && picture.format == AV_PIX_FMT_GRAY8 && picture.width == par.width &&
        picture.height == par.height) {
      image = takeBuffer(pool, par.height, par.width, CV_8UC1);
      const cv::Mat y(par.height, par.width, CV_8UC1, picture.data[0], static_cast<std::size_t>(picture.linesize[0]));
      y.copyTo(image);
      return true;
    }
    if (options.luma) {
      cv::Mat bgr;
      if (!decoder.toBgr(bgr_scratch, bgr)) return false;
      image = takeBuffer(pool, bgr.rows, bgr.cols, CV_8UC1);
      cv::cvtColor(bgr, image, cv::COLOR_BGR2GRAY);
      return true;
    }
    const auto [coded_w, coded_h] = decoder.codedSize();
    cv::Mat buffer = takeBuffer(pool, coded_h, paddedBgrCols(coded_w), CV_8UC3);
    return decoder.toBgr(buffer, image);
  }
};

VideoFileSource::VideoFileSource(const std::string& video_path, const std::string& frames_csv_path,
                                 const VideoReadOptions& options)
    : impl_(std::make_unique<Impl>()), video_path_(video_path), csv_path_(frames_csv_path) {
  impl_->options = options;
  if (!frames_csv_path.empty()) utc_ = readFramesCsv(frames_csv_path);
  if (!std::ifstream(video_path)) throw CaptureError(video_path + ": cannot read video file");
  if (!impl_->decoder.open(video_path, options.decoder_threads)) {
    throw CaptureError(video_path + ": cannot decode video (not a format FFmpeg reads?)");
  }
}

VideoFileSource::~VideoFileSource() = default;

bool VideoFileSource::next(core::Frame& frame) {
  cv::Mat img;
  const bool got = impl_->decoder.decode() && impl_->convert(img) && !img.empty();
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
