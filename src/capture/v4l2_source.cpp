// V4L2 backend: open, QUERYCAP, S_INPUT, S_FMT, REQBUFS (mmap), QBUF/DQBUF with a poll timeout.
#include "monoalt/capture/v4l2_source.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <vector>

#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "monoalt/core/time.hpp"

namespace monoalt::capture {
namespace {

int xioctl(int fd, unsigned long request, void* arg) {
  int r = 0;
  do {
    r = ioctl(fd, request, arg);
  } while (r == -1 && errno == EINTR);
  return r;
}

double clockSeconds(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::string fourcc(std::uint32_t f) {
  std::string s(4, ' ');
  for (int i = 0; i < 4; ++i) s[static_cast<std::size_t>(i)] = static_cast<char>((f >> (8 * i)) & 0xff);
  return s;
}

FieldOrder toFieldOrder(std::uint32_t field) {
  switch (field) {
    case V4L2_FIELD_NONE: return FieldOrder::progressive;
    case V4L2_FIELD_INTERLACED_TB: return FieldOrder::interlaced_top_first;
    case V4L2_FIELD_INTERLACED_BT: return FieldOrder::interlaced_bottom_first;
    // NTSC is bottom field first and PAL top first by the V4L2 rules for V4L2_FIELD_INTERLACED.
    case V4L2_FIELD_INTERLACED: return FieldOrder::interlaced_unknown;
    default: return FieldOrder::other;
  }
}

}  // namespace

const char* fieldOrderName(FieldOrder f) {
  switch (f) {
    case FieldOrder::progressive: return "progressive";
    case FieldOrder::interlaced_top_first: return "interlaced, top field first";
    case FieldOrder::interlaced_bottom_first: return "interlaced, bottom field first";
    case FieldOrder::interlaced_unknown: return "interlaced (order by video standard)";
    case FieldOrder::other: return "other";
  }
  return "other";
}

struct V4l2Source::Impl {
  V4l2Params p;
  int fd = -1;
  struct Buffer {
    void* start = MAP_FAILED;
    std::size_t length = 0;
  };
  std::vector<Buffer> buffers;
  bool streaming = false;
  FieldOrder field_order = FieldOrder::progressive;
  std::string driver, card;
  std::uint32_t bytes_per_line = 0;
  double frame_period_s = core::kNtscFramePeriod_s;
  int index = 0;

  [[noreturn]] void fail(const std::string& what, int err) const {
    throw CaptureError(p.device + ": " + what + ": " + std::strerror(err));
  }

  void teardown() noexcept {
    if (fd >= 0 && streaming) {
      v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      xioctl(fd, VIDIOC_STREAMOFF, &type);
    }
    streaming = false;
    for (Buffer& b : buffers) {
      if (b.start != MAP_FAILED) munmap(b.start, b.length);
    }
    buffers.clear();
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
};

V4l2Source::V4l2Source(const V4l2Params& params) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.p = params;
  try {
    struct stat st{};
    if (stat(params.device.c_str(), &st) != 0) {
      if (errno == ENOENT) throw CaptureError(params.device + ": no such capture device (card unplugged? see docs/99-monoalt-capture.rules)");
      m.fail("cannot stat", errno);
    }
    if (!S_ISCHR(st.st_mode)) throw CaptureError(params.device + ": not a V4L2 device (not a character device)");
    m.fd = open(params.device.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (m.fd < 0) m.fail(errno == EBUSY ? "device busy (another program has it open?)" : "cannot open", errno);

    v4l2_capability cap{};
    if (xioctl(m.fd, VIDIOC_QUERYCAP, &cap) != 0) {
      throw CaptureError(params.device + ": not a V4L2 device (VIDIOC_QUERYCAP: " + std::strerror(errno) + ")");
    }
    m.driver = reinterpret_cast<const char*>(cap.driver);
    m.card = reinterpret_cast<const char*>(cap.card);
    const std::uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
    if (!(caps & V4L2_CAP_VIDEO_CAPTURE)) throw CaptureError(params.device + ": " + m.card + " cannot capture video");
    if (!(caps & V4L2_CAP_STREAMING)) throw CaptureError(params.device + ": " + m.card + " has no streaming I/O");

    int input = params.input;
    if (xioctl(m.fd, VIDIOC_S_INPUT, &input) != 0) {
      m.fail("cannot select input " + std::to_string(params.input) + " (capture.*.input)", errno);
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<std::uint32_t>(params.width);
    fmt.fmt.pix.height = static_cast<std::uint32_t>(params.height);
    const std::uint32_t want = params.pixel_format == PixelFormat::yuyv ? V4L2_PIX_FMT_YUYV : V4L2_PIX_FMT_GREY;
    fmt.fmt.pix.pixelformat = want;
    fmt.fmt.pix.field = V4L2_FIELD_INTERLACED;
    if (xioctl(m.fd, VIDIOC_S_FMT, &fmt) != 0) m.fail("VIDIOC_S_FMT refused", errno);
    if (fmt.fmt.pix.pixelformat != want || fmt.fmt.pix.width != static_cast<std::uint32_t>(params.width) ||
        fmt.fmt.pix.height != static_cast<std::uint32_t>(params.height)) {
      throw CaptureError(params.device + ": driver offers " + std::to_string(fmt.fmt.pix.width) + "x" +
                         std::to_string(fmt.fmt.pix.height) + " " + fourcc(fmt.fmt.pix.pixelformat) + ", not the " +
                         std::to_string(params.width) + "x" + std::to_string(params.height) + " " + fourcc(want) +
                         " configured");
    }
    m.field_order = toFieldOrder(fmt.fmt.pix.field);
    m.bytes_per_line = fmt.fmt.pix.bytesperline;
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(m.fd, VIDIOC_G_PARM, &parm) == 0 && parm.parm.capture.timeperframe.denominator > 0 &&
        parm.parm.capture.timeperframe.numerator > 0) {
      m.frame_period_s = double(parm.parm.capture.timeperframe.numerator) / parm.parm.capture.timeperframe.denominator;
    }

    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(params.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(m.fd, VIDIOC_REQBUFS, &req) != 0) m.fail("VIDIOC_REQBUFS (mmap) refused", errno);
    if (req.count < 2) throw CaptureError(params.device + ": driver gave " + std::to_string(req.count) + " buffers, need 2");
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (xioctl(m.fd, VIDIOC_QUERYBUF, &buf) != 0) m.fail("VIDIOC_QUERYBUF", errno);
      Impl::Buffer b;
      b.length = buf.length;
      b.start = mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, m.fd, buf.m.offset);
      if (b.start == MAP_FAILED) m.fail("mmap", errno);
      m.buffers.push_back(b);
      if (xioctl(m.fd, VIDIOC_QBUF, &buf) != 0) m.fail("VIDIOC_QBUF", errno);
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(m.fd, VIDIOC_STREAMON, &type) != 0) m.fail("VIDIOC_STREAMON", errno);
    m.streaming = true;
  } catch (...) {
    m.teardown();
    throw;
  }
}

V4l2Source::~V4l2Source() { impl_->teardown(); }

bool V4l2Source::next(core::Frame& frame) {
  Impl& m = *impl_;
  pollfd pfd{m.fd, POLLIN, 0};
  const int timeout_ms = static_cast<int>(std::lround(m.p.frame_timeout_s * 1000.0));
  int r = 0;
  do {
    r = poll(&pfd, 1, timeout_ms);
  } while (r < 0 && errno == EINTR);
  if (r < 0) m.fail("poll", errno);
  if (r == 0) {
    throw CaptureError(m.p.device + ": no frame for " + std::to_string(timeout_ms) + " ms (no video signal or card stalled)");
  }
  if (pfd.revents & (POLLERR | POLLHUP | POLLNVAL)) throw CaptureError(m.p.device + ": device gone (unplugged?)");
  v4l2_buffer buf{};
  buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  buf.memory = V4L2_MEMORY_MMAP;
  if (xioctl(m.fd, VIDIOC_DQBUF, &buf) != 0) {
    if (errno == EAGAIN) return next(frame);
    m.fail(errno == ENODEV ? "device gone (unplugged?)" : "VIDIOC_DQBUF", errno);
  }
  // The driver's timestamp is CLOCK_MONOTONIC (V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC); carry it to
  // UTC through the offset between the two clocks now, which only NTP slewing changes.
  const double ts = static_cast<double>(buf.timestamp.tv_sec) + 1e-6 * static_cast<double>(buf.timestamp.tv_usec);
  double utc = clockSeconds(CLOCK_REALTIME);
  if ((buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC && ts > 0.0) {
    utc += ts - clockSeconds(CLOCK_MONOTONIC);
    if ((buf.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_EOF) utc -= m.frame_period_s;
  } else {
    utc -= m.frame_period_s;  // no usable timestamp: the frame ended about now
  }
  if (m.field_order == FieldOrder::interlaced_bottom_first) utc += 0.5 * m.frame_period_s;

  if (buf.flags & V4L2_BUF_FLAG_ERROR) {  // a torn frame (signal glitch): skip it, keep streaming
    if (xioctl(m.fd, VIDIOC_QBUF, &buf) != 0) m.fail("VIDIOC_QBUF", errno);
    return next(frame);
  }
  const int type = m.p.pixel_format == PixelFormat::yuyv ? CV_8UC2 : CV_8UC1;
  const cv::Mat view(m.p.height, m.p.width, type, m.buffers[buf.index].start, m.bytes_per_line);
  view.copyTo(frame.image);
  frame.utc_s = utc;
  frame.index = m.index++;
  if (xioctl(m.fd, VIDIOC_QBUF, &buf) != 0) m.fail("VIDIOC_QBUF", errno);
  return true;
}

std::string V4l2Source::describe() const {
  return "v4l2:" + impl_->p.device + " (" + impl_->card + ", " + fieldOrderName(impl_->field_order) + ")";
}

}  // namespace monoalt::capture
