#include "ffmpeg_decoder.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <thread>

extern "C" {
#include <libavutil/dict.h>
}

#include "ffmpeg_log.hpp"

namespace monoalt::capture {
namespace {

// Decode errors in a row before the stream counts as ended (as cv::VideoCapture does).
constexpr int kMaxDecodeErrors = 64;

}  // namespace

FfmpegDecoder::~FfmpegDecoder() {
  sws_freeContext(sws_);
  av_frame_free(&picture_);
  av_packet_free(&packet_);
  avcodec_free_context(&codec_);
  avformat_close_input(&format_);
}

bool FfmpegDecoder::open(const std::string& path, int threads) {
  quietFfmpeg();
  if (avformat_open_input(&format_, path.c_str(), nullptr, nullptr) < 0) return false;
  if (avformat_find_stream_info(format_, nullptr) < 0) return false;
  stream_ = av_find_best_stream(format_, AVMEDIA_TYPE_VIDEO, -1, -1, nullptr, 0);
  if (stream_ < 0) return false;
  const AVCodecParameters* par = format_->streams[stream_]->codecpar;
  const AVCodec* decoder = avcodec_find_decoder(par->codec_id);
  if (decoder == nullptr) return false;
  codec_ = avcodec_alloc_context3(decoder);
  if (codec_ == nullptr || avcodec_parameters_to_context(codec_, par) < 0) return false;
  // 0: one thread per core, capped at 16, as cv::VideoCapture sets it (FFmpeg's own 0 is one more).
  const int cores = static_cast<int>(std::thread::hardware_concurrency());
  codec_->thread_count = threads > 0 ? threads : std::clamp(cores, 1, 16);
  if (avcodec_open2(codec_, decoder, nullptr) < 0) return false;
  packet_ = av_packet_alloc();
  picture_ = av_frame_alloc();
  return packet_ != nullptr && picture_ != nullptr;
}

bool FfmpegDecoder::decode() {
  int errors = 0;
  while (!ended_) {
    const int got = avcodec_receive_frame(codec_, picture_);
    if (got == 0) return true;
    if (got == AVERROR_EOF) break;
    if (got != AVERROR(EAGAIN)) {
      if (++errors > kMaxDecodeErrors) break;
      continue;
    }
    if (draining_) break;
    const int read = av_read_frame(format_, packet_);
    if (read == AVERROR(EAGAIN)) continue;
    if (read < 0) {  // end of file, or a damaged one: what the decoder holds still comes out
      draining_ = true;
      avcodec_send_packet(codec_, nullptr);
      continue;
    }
    if (packet_->stream_index != stream_) {
      av_packet_unref(packet_);
      continue;
    }
    const int sent = avcodec_send_packet(codec_, packet_);
    av_packet_unref(packet_);
    if (sent < 0 && sent != AVERROR(EAGAIN)) break;
  }
  ended_ = true;
  return false;
}

std::pair<int, int> FfmpegDecoder::codedSize() const {
  return {std::max(codec_->coded_width, picture_->width), std::max(codec_->coded_height, picture_->height)};
}

bool FfmpegDecoder::toBgr(cv::Mat& out, cv::Mat& visible) {
  const auto [coded_w, coded_h] = codedSize();
  sws_ = sws_getCachedContext(sws_, coded_w, coded_h, static_cast<AVPixelFormat>(picture_->format), coded_w, coded_h,
                              AV_PIX_FMT_BGR24, SWS_BICUBIC, nullptr, nullptr, nullptr);
  if (sws_ == nullptr) return false;
  const int cols = paddedBgrCols(coded_w);
  if (out.rows != coded_h || out.cols != cols || out.type() != CV_8UC3) out.create(coded_h, cols, CV_8UC3);
  std::uint8_t* dst[4] = {out.data, nullptr, nullptr, nullptr};
  const int dst_stride[4] = {static_cast<int>(out.step[0]), 0, 0, 0};
  sws_scale(sws_, picture_->data, picture_->linesize, 0, picture_->height, dst, dst_stride);
  const AVCodecParameters& par = parameters();
  visible = out(cv::Rect(0, 0, std::min(par.width, coded_w), std::min(par.height, coded_h)));
  return true;
}

double FfmpegDecoder::pictureTime_s() const {
  const std::int64_t ts = picture_->best_effort_timestamp;
  if (ts == AV_NOPTS_VALUE) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(ts) * av_q2d(format_->streams[stream_]->time_base);
}

double FfmpegDecoder::nominalRate_fps() const {
  const AVStream* s = format_->streams[stream_];
  AVRational r = s->avg_frame_rate;
  if (r.num <= 0 || r.den <= 0) r = s->r_frame_rate;
  if (r.num <= 0 || r.den <= 0) return std::numeric_limits<double>::quiet_NaN();
  return av_q2d(r);
}

std::string FfmpegDecoder::creationTime() const {
  for (AVDictionary* tags : {format_->metadata, format_->streams[stream_]->metadata}) {
    const AVDictionaryEntry* e = av_dict_get(tags, "creation_time", nullptr, 0);
    if (e != nullptr && e->value != nullptr && e->value[0] != '\0') return e->value;
  }
  return {};
}

VideoFieldOrder FfmpegDecoder::declaredFieldOrder() const {
  switch (parameters().field_order) {
    case AV_FIELD_PROGRESSIVE: return VideoFieldOrder::progressive;
    // FFmpeg names coded order, then display (time) order: TB is top coded, bottom shown first.
    case AV_FIELD_TT:
    case AV_FIELD_BT: return VideoFieldOrder::top_first;
    case AV_FIELD_BB:
    case AV_FIELD_TB: return VideoFieldOrder::bottom_first;
    default: return VideoFieldOrder::unknown;
  }
}

double FfmpegDecoder::duration_s() const {
  if (format_->duration <= 0) return std::numeric_limits<double>::quiet_NaN();
  return static_cast<double>(format_->duration) / AV_TIME_BASE;
}

std::string FfmpegDecoder::codecName() const { return codec_ != nullptr ? codec_->codec->name : ""; }

}  // namespace monoalt::capture
