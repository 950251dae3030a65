// Video (Matroska: FFV1, FFVHuff, H.264, MJPEG) and PNG files encoded with FFmpeg, in place of
// cv::VideoWriter and cv::imwrite; the settings follow OpenCV 4.6's FFmpeg writer.
#include "monoalt/capture/media_writer.hpp"

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>

#include <opencv2/imgproc.hpp>

extern "C" {
#include <libavcodec/avcodec.h>
#include <libavformat/avformat.h>
#include <libavutil/error.h>
#include <libavutil/opt.h>
#include <libswscale/swscale.h>
}

#include "ffmpeg_log.hpp"

namespace monoalt::capture {
namespace {

std::string avError(int code) {
  char text[AV_ERROR_MAX_STRING_SIZE] = {};
  av_strerror(code, text, sizeof text);
  return text;
}

/// The one-line error of a file that cannot be written: what failed, then FFmpeg's reason.
[[noreturn]] void fail(const std::string& path, const std::string& what, int code) {
  throw MediaWriteError(path + ": " + what + (code < 0 ? ": " + avError(code) : std::string()));
}

/// Copies the first `rows` rows of `bytes` bytes each from an image into a frame plane.
void copyRows(const cv::Mat& image, int rows, int bytes, uint8_t* dst, int dst_step) {
  for (int y = 0; y < rows; ++y) std::memcpy(dst + static_cast<std::ptrdiff_t>(y) * dst_step, image.ptr(y), bytes);
}

}  // namespace

const char* videoCodecName(VideoCodec codec) {
  switch (codec) {
    case VideoCodec::ffv1: return "FFV1";
    case VideoCodec::ffvhuff: return "FFVHuff";
    case VideoCodec::h264: return "H.264";
    case VideoCodec::mjpeg: return "MJPEG";
  }
  return "?";
}

struct VideoFileWriter::Impl {
  std::string path;
  std::string codec_name;
  AVFormatContext* format = nullptr;
  AVCodecContext* codec = nullptr;
  AVStream* stream = nullptr;
  AVFrame* picture = nullptr;  // what the encoder takes
  AVFrame* input = nullptr;    // the caller's pixels, padded, when swscale converts them
  AVPacket* packet = nullptr;
  SwsContext* sws = nullptr;
  int width = 0, height = 0, type = 0;
  std::int64_t frames = 0;
  bool header_written = false;
  bool finished = false;

  ~Impl() {
    sws_freeContext(sws);
    av_packet_free(&packet);
    av_frame_free(&input);
    av_frame_free(&picture);
    avcodec_free_context(&codec);
    if (format != nullptr) {
      if (format->pb != nullptr) avio_closep(&format->pb);
      avformat_free_context(format);
    }
  }

  [[noreturn]] void fail(const std::string& what, int code) const { capture::fail(path, what, code); }

  /// Sends one frame (nullptr: flush) and writes what the encoder gives back.
  void encode(const AVFrame* frame) {
    int r = avcodec_send_frame(codec, frame);
    if (r < 0) fail("cannot encode " + codec_name, r);
    for (;;) {
      r = avcodec_receive_packet(codec, packet);
      if (r == AVERROR(EAGAIN) || r == AVERROR_EOF) return;
      if (r < 0) fail("cannot encode " + codec_name, r);
      av_packet_rescale_ts(packet, codec->time_base, stream->time_base);
      packet->stream_index = stream->index;
      r = av_write_frame(format, packet);
      av_packet_unref(packet);
      if (r < 0) fail("cannot write", r);
    }
  }
};

VideoFileWriter::VideoFileWriter(const std::string& path, VideoCodec kind, double fps, cv::Size size, bool colour)
    : impl_(std::make_unique<Impl>()) {
  quietFfmpeg();
  Impl& m = *impl_;
  m.path = path;
  m.codec_name = videoCodecName(kind);
  // As cv::VideoWriter: an odd column or row is dropped (swscale wants even sizes).
  m.width = size.width & -2;
  m.height = size.height & -2;
  m.type = colour ? CV_8UC3 : CV_8UC1;
  if (m.width <= 0 || m.height <= 0) {
    m.fail("cannot write a " + std::to_string(size.width) + "x" + std::to_string(size.height) + " video", 0);
  }
  if (!(fps > 0.0) || !std::isfinite(fps)) m.fail("cannot write a video at " + std::to_string(fps) + " frames/s", 0);

  const AVCodecID id = kind == VideoCodec::ffv1      ? AV_CODEC_ID_FFV1
                       : kind == VideoCodec::ffvhuff ? AV_CODEC_ID_FFVHUFF
                       : kind == VideoCodec::h264    ? AV_CODEC_ID_H264
                                                     : AV_CODEC_ID_MJPEG;
  const AVPixelFormat input_format = colour ? AV_PIX_FMT_BGR24 : AV_PIX_FMT_GRAY8;
  AVPixelFormat codec_format = AV_PIX_FMT_YUV420P;
  double bitrate_scale = 1.0;
  if (kind == VideoCodec::ffv1) {
    codec_format = colour ? AV_PIX_FMT_BGR0 : AV_PIX_FMT_GRAY8;
  } else if (kind == VideoCodec::ffvhuff) {
    // Packed rgb24 (swscale only reorders the bytes: lossless) with HuffYUV's green-decorrelated
    // left prediction is the smallest of its RGB layouts here; bgra and planar gbrp came out 23-27 %
    // larger on a simulated flight (docs/performance_history.md, "Memory while recording").
    codec_format = colour ? AV_PIX_FMT_RGB24 : AV_PIX_FMT_GRAY8;
  } else if (kind == VideoCodec::mjpeg) {
    codec_format = AV_PIX_FMT_YUVJ420P;
    bitrate_scale = 3.0;
  }
  const AVCodec* encoder = avcodec_find_encoder(id);
  if (encoder == nullptr) m.fail("this FFmpeg has no " + m.codec_name + " encoder", 0);

  int r = avformat_alloc_output_context2(&m.format, nullptr, nullptr, path.c_str());
  if (r < 0 || m.format == nullptr) m.fail("cannot tell the video container from the file name", r);
  m.format->max_delay = static_cast<int>(0.7 * AV_TIME_BASE);
  m.stream = avformat_new_stream(m.format, nullptr);
  m.codec = avcodec_alloc_context3(encoder);
  m.packet = av_packet_alloc();
  m.picture = av_frame_alloc();
  if (m.stream == nullptr || m.codec == nullptr || m.packet == nullptr || m.picture == nullptr) {
    m.fail("out of memory", AVERROR(ENOMEM));
  }

  // The numbers cv::VideoWriter sets (a bit rate of scale x pixels/s, raised by half twice; qmin 3;
  // an intra frame every 12), so that the lossy codecs encode as before.
  const double bitrate = std::min(bitrate_scale * fps * m.width * m.height, static_cast<double>(INT_MAX) / 2);
  const std::int64_t rounded = static_cast<int>(bitrate + 0.5);
  AVCodecContext* c = m.codec;
  c->bit_rate = std::min<std::int64_t>(rounded + rounded / 2, INT_MAX);
  c->qmin = 3;
  c->width = m.width;
  c->height = m.height;
  // Time base 1/fps, as a decimal fraction within 0.001 frames/s (29.97 -> 100/2997).
  int rate = static_cast<int>(fps + 0.5);
  int rate_base = 1;
  while (std::fabs(static_cast<double>(rate) / rate_base - fps) > 0.001) {
    rate_base *= 10;
    rate = static_cast<int>(fps * rate_base + 0.5);
  }
  c->time_base = AVRational{rate_base, rate};
  c->gop_size = 12;
  c->pix_fmt = codec_format;
  if (id == AV_CODEC_ID_H264) {
    // libx264's preset picks the GOP and qmin; quality by CRF 23 rather than a bit rate.
    c->gop_size = -1;
    c->qmin = -1;
    c->bit_rate = 0;
    av_opt_set(c->priv_data, "crf", "23", 0);
  } else if (id == AV_CODEC_ID_FFVHUFF) {
    // Huffman tables fitted to each frame rather than fixed ones: 7-28 % smaller files for ~0.1 ms
    // a frame, still one pass and deterministic (non_deterministic stays off). Median prediction
    // is grey only (the RGB modes refuse it).
    av_opt_set_int(c->priv_data, "context", 1, 0);
    if (!colour) av_opt_set(c->priv_data, "pred", "median", 0);
  }
  if ((m.format->oformat->flags & AVFMT_GLOBALHEADER) != 0) c->flags |= AV_CODEC_FLAG_GLOBAL_HEADER;
  m.stream->avg_frame_rate = AVRational{rate, rate_base};
  m.stream->time_base = c->time_base;
  const std::int64_t raised = std::min<std::int64_t>(c->bit_rate + static_cast<std::int64_t>(bitrate / 2), INT_MAX);
  c->bit_rate_tolerance = static_cast<int>(raised);
  c->bit_rate = raised;
  // thread_count stays the encoder's default, as cv::VideoWriter left it: libx264's is "auto"
  // (x264 frame threads, which change the pictures), the others' one thread.
  r = avcodec_open2(c, encoder, nullptr);
  if (r < 0) m.fail(std::string("cannot open the ") + encoder->name + " encoder", r);
  r = avcodec_parameters_from_context(m.stream->codecpar, c);
  if (r < 0) m.fail("cannot set the stream parameters", r);

  m.picture->format = codec_format;
  m.picture->width = m.width;
  m.picture->height = m.height;
  r = av_frame_get_buffer(m.picture, 0);
  if (r < 0) m.fail("cannot allocate a frame", r);
  if (codec_format != input_format) {
    m.input = av_frame_alloc();
    if (m.input == nullptr) m.fail("out of memory", AVERROR(ENOMEM));
    m.input->format = input_format;
    m.input->width = m.width;
    m.input->height = m.height;
    r = av_frame_get_buffer(m.input, 32);  // padded: swscale's SIMD may read past a row's end
    if (r < 0) m.fail("cannot allocate a frame", r);
    m.sws = sws_getContext(m.width, m.height, input_format, m.width, m.height, codec_format, SWS_BICUBIC, nullptr,
                           nullptr, nullptr);
    if (m.sws == nullptr) m.fail("cannot convert the pixels for " + m.codec_name, 0);
  }

  if ((m.format->oformat->flags & AVFMT_NOFILE) == 0) {
    r = avio_open(&m.format->pb, path.c_str(), AVIO_FLAG_WRITE);
    if (r < 0) m.fail("cannot create", r);
  }
  r = avformat_write_header(m.format, nullptr);
  if (r < 0) {
    avio_closep(&m.format->pb);
    std::remove(path.c_str());
    m.fail("cannot write the " + std::string(m.format->oformat->name) + " header", r);
  }
  m.header_written = true;
}

VideoFileWriter::~VideoFileWriter() {
  if (!impl_) return;
  try {
    finish();
  } catch (const MediaWriteError&) {  // nowhere to report it: finish() is the place to see it
  }
}

VideoFileWriter::VideoFileWriter(VideoFileWriter&&) noexcept = default;
VideoFileWriter& VideoFileWriter::operator=(VideoFileWriter&&) noexcept = default;

const std::string& VideoFileWriter::path() const { return impl_->path; }

void VideoFileWriter::write(const cv::Mat& image) {
  Impl& m = *impl_;
  if (m.finished) m.fail("frame written after the video was finished", 0);
  if (image.type() != m.type || (image.cols & -2) != m.width || (image.rows & -2) != m.height) {
    m.fail("frame " + std::to_string(m.frames) + " is " + std::to_string(image.cols) + "x" +
               std::to_string(image.rows) + " with " + std::to_string(image.channels()) +
               " channels, the video " + std::to_string(m.width) + "x" + std::to_string(m.height) + " with " +
               std::to_string(CV_MAT_CN(m.type)),
           0);
  }
  int r = av_frame_make_writable(m.picture);  // the encoder may still hold the last one
  if (r < 0) m.fail("cannot allocate a frame", r);
  const int row_bytes = m.width * image.channels();
  if (m.sws != nullptr) {
    copyRows(image, m.height, row_bytes, m.input->data[0], m.input->linesize[0]);
    if (sws_scale(m.sws, m.input->data, m.input->linesize, 0, m.height, m.picture->data, m.picture->linesize) < 0) {
      m.fail("cannot convert the pixels for " + m.codec_name, 0);
    }
  } else {
    copyRows(image, m.height, row_bytes, m.picture->data[0], m.picture->linesize[0]);
  }
  m.picture->pts = m.frames++;
  m.encode(m.picture);
}

void VideoFileWriter::flush() {
  Impl& m = *impl_;
  if (m.finished || !m.header_written) return;
  int r = av_write_frame(m.format, nullptr);  // Matroska: ends the cluster, writing it out
  if (r < 0) m.fail("cannot write", r);
  avio_flush(m.format->pb);
  r = m.format->pb->error;
  if (r < 0) m.fail("cannot write", r);
}

void VideoFileWriter::finish() {
  Impl& m = *impl_;
  if (m.finished || !m.header_written) return;
  m.finished = true;
  if (m.frames > 0) m.encode(nullptr);  // the frames the encoder still holds
  int r = av_write_trailer(m.format);
  if (r < 0) m.fail("cannot finish the video", r);
  r = avio_closep(&m.format->pb);
  if (r < 0) m.fail("cannot close", r);
}

std::vector<std::uint8_t> encodePng(const cv::Mat& image, const std::string& what, PngOptions options) {
  quietFfmpeg();
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) {
    throw MediaWriteError(what + ": cannot write this image as PNG (8-bit grey or BGR only)");
  }
  struct Resources {
    AVCodecContext* codec = nullptr;
    AVFrame* frame = nullptr;
    AVPacket* packet = nullptr;
    ~Resources() {
      av_packet_free(&packet);
      av_frame_free(&frame);
      avcodec_free_context(&codec);
    }
  } res;
  auto fail = [&](const std::string& why, int code) { capture::fail(what, why, code); };
  const AVCodec* encoder = avcodec_find_encoder(AV_CODEC_ID_PNG);
  if (encoder == nullptr) fail("this FFmpeg has no PNG encoder", 0);
  res.codec = avcodec_alloc_context3(encoder);
  res.frame = av_frame_alloc();
  res.packet = av_packet_alloc();
  if (res.codec == nullptr || res.frame == nullptr || res.packet == nullptr) fail("out of memory", AVERROR(ENOMEM));
  const bool colour = image.channels() == 3;
  res.codec->width = image.cols;
  res.codec->height = image.rows;
  res.codec->pix_fmt = colour ? AV_PIX_FMT_RGB24 : AV_PIX_FMT_GRAY8;
  res.codec->time_base = AVRational{1, 1};
  res.codec->compression_level = options.compression_level;
  AVDictionary* encoder_options = nullptr;
  if (options.predict) av_dict_set(&encoder_options, "pred", "mixed", 0);
  int r = avcodec_open2(res.codec, encoder, &encoder_options);
  av_dict_free(&encoder_options);
  if (r < 0) fail("cannot open the PNG encoder", r);
  res.frame->format = res.codec->pix_fmt;
  res.frame->width = image.cols;
  res.frame->height = image.rows;
  r = av_frame_get_buffer(res.frame, 0);
  if (r < 0) fail("cannot allocate a frame", r);
  cv::Mat plane(image.rows, image.cols, image.type(), res.frame->data[0], static_cast<std::size_t>(res.frame->linesize[0]));
  if (colour) {
    cv::cvtColor(image, plane, cv::COLOR_BGR2RGB);
  } else {
    image.copyTo(plane);
  }
  r = avcodec_send_frame(res.codec, res.frame);
  if (r >= 0) r = avcodec_send_frame(res.codec, nullptr);
  if (r < 0) fail("cannot encode PNG", r);
  std::vector<std::uint8_t> png;
  while ((r = avcodec_receive_packet(res.codec, res.packet)) == 0) {
    png.insert(png.end(), res.packet->data, res.packet->data + res.packet->size);
    av_packet_unref(res.packet);
  }
  if (r != AVERROR_EOF) fail("cannot encode PNG", r);
  return png;
}

void writePng(const std::string& path, const cv::Mat& image) {
  // zlib's fastest and no filter, as cv::imwrite's defaults.
  const std::vector<std::uint8_t> png = encodePng(image, path, PngOptions{1, false});
  std::FILE* out = std::fopen(path.c_str(), "wb");
  if (out == nullptr) capture::fail(path, std::string("cannot create: ") + std::strerror(errno), 0);
  bool ok = std::fwrite(png.data(), 1, png.size(), out) == png.size();
  ok = std::fclose(out) == 0 && ok;
  if (!ok) capture::fail(path, "cannot write", 0);
}

}  // namespace monoalt::capture
