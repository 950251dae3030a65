#include "monoalt/capture/recording_reader.hpp"

#include <fstream>

#include "ffmpeg_decoder.hpp"
#include "monoalt/capture/frame_source.hpp"

namespace monoalt::capture {

struct RecordingReader::Impl {
  FfmpegDecoder decoder;
  cv::Mat buffer;
};

RecordingReader::RecordingReader(const std::string& path) : impl_(std::make_unique<Impl>()), path_(path) {
  if (!std::ifstream(path)) throw CaptureError(path + ": cannot read video file");
  // One decoder thread: the pictures come out in order at once, whatever the codec's delay.
  if (!impl_->decoder.open(path, 1)) throw CaptureError(path + ": cannot decode video (not a format FFmpeg reads?)");
}

RecordingReader::~RecordingReader() = default;

bool RecordingReader::next(cv::Mat& bgr, double& pts_s) {
  if (!impl_->decoder.decode()) return false;
  if (!impl_->decoder.toBgr(impl_->buffer, bgr)) throw CaptureError(path_ + ": cannot convert a picture to BGR");
  pts_s = impl_->decoder.pictureTime_s();
  return true;
}

cv::Size RecordingReader::size() const {
  const AVCodecParameters& par = impl_->decoder.parameters();
  return {par.width, par.height};
}
double RecordingReader::nominalRate_fps() const { return impl_->decoder.nominalRate_fps(); }
double RecordingReader::duration_s() const { return impl_->decoder.duration_s(); }
std::string RecordingReader::creationTime() const { return impl_->decoder.creationTime(); }
VideoFieldOrder RecordingReader::declaredFieldOrder() const { return impl_->decoder.declaredFieldOrder(); }
std::string RecordingReader::codecName() const { return impl_->decoder.codecName(); }

}  // namespace monoalt::capture
