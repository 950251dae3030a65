// File-backed frame source: OpenCV/FFmpeg decoding plus the frames CSV's timestamps.
#include <charconv>
#include <cmath>
#include <fstream>

#include <opencv2/videoio.hpp>

#include "monoalt/capture/frame_source.hpp"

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
  std::ifstream in(path);
  if (!in) throw CaptureError(path + ": cannot read frames CSV");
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

struct VideoFileSource::Impl {
  cv::VideoCapture cap;
};

VideoFileSource::VideoFileSource(const std::string& video_path, const std::string& frames_csv_path)
    : impl_(std::make_unique<Impl>()), video_path_(video_path), csv_path_(frames_csv_path) {
  utc_ = readFramesCsv(frames_csv_path);
  if (!std::ifstream(video_path)) throw CaptureError(video_path + ": cannot read video file");
  if (!impl_->cap.open(video_path, cv::CAP_FFMPEG)) {
    throw CaptureError(video_path + ": cannot decode video (not a format FFmpeg reads?)");
  }
}

VideoFileSource::~VideoFileSource() = default;

bool VideoFileSource::next(core::Frame& frame) {
  cv::Mat img;
  const bool got = impl_->cap.read(img) && !img.empty();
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
  frame.image = img;
  ++next_index_;
  return true;
}

std::string VideoFileSource::describe() const { return "file:" + video_path_; }

}  // namespace monoalt::capture
