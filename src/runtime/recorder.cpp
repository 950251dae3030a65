// Session recording: one writer thread per camera, frames CSV flushed per row.
#include "monoalt/runtime/recorder.hpp"

#include <atomic>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/runtime/telemetry.hpp"

namespace monoalt::runtime {
namespace {

// About 10 s of video at 30 fps: a writer this far behind is not going to catch up.
constexpr std::size_t kMaxQueued = 300;

struct StreamWriter {
  std::string name, dir;
  capture::VideoCodec codec = capture::VideoCodec::ffvhuff;
  bool luma_only = false;
  std::mutex mutex;
  std::condition_variable changed;
  std::deque<core::Frame> queue;
  bool closing = false;
  std::uint64_t dropped = 0;
  std::string error;
  std::thread worker;
  std::atomic<bool>* failed = nullptr;  ///< the recording's: set on this stream's write error

  void run() {
    try {
      encode();
    } catch (const capture::MediaWriteError& e) {
      {
        std::lock_guard lock(mutex);
        error = e.what();
        dropped += queue.size();  // never written
        queue.clear();
      }
      failed->store(true);
    }
  }

  /// Writes queued frames until closed; a video that cannot be written ends the stream.
  void encode() {
    std::optional<capture::VideoFileWriter> video;
    struct CsvCloser {
      std::FILE* file = nullptr;
      ~CsvCloser() {
        if (file != nullptr) std::fclose(file);
      }
    } csv;
    int index = 0;
    // The converted picture, one buffer for the whole session: a fresh one per frame was 0.3-0.9 MB
    // of allocator churn 30 times a second in this thread's arena.
    cv::Mat converted;
    for (;;) {
      core::Frame f;
      {
        std::unique_lock lock(mutex);
        changed.wait(lock, [&] { return !queue.empty() || closing; });
        if (queue.empty()) break;
        f = std::move(queue.front());
        queue.pop_front();
      }
      cv::Mat image = f.image;
      const bool convert = (luma_only && image.type() == CV_8UC3) || image.type() == CV_8UC2;
      if (luma_only && image.type() == CV_8UC3) {
        cv::cvtColor(f.image, converted, cv::COLOR_BGR2GRAY);  // the pipeline's own conversion (extractField)
      } else if (image.type() == CV_8UC2) {
        if (luma_only) {
          cv::extractChannel(f.image, converted, 0);  // YUYV's Y, exactly what the pipeline used
        } else {
          cv::cvtColor(f.image, converted, cv::COLOR_YUV2BGR_YUYV);
        }
      }
      if (convert) {
        image = converted;
        f.image.release();  // the capture's buffer goes back to its pool before the encoding
      }
      if (!video) {
        // Lossless: the session replays to exactly what the daemon saw.
        video.emplace(dir + "/" + name + ".mkv", codec, 1.0 / core::kNtscFramePeriod_s, image.size(),
                      image.channels() == 3);
        csv.file = std::fopen((dir + "/" + name + ".csv").c_str(), "w");
        if (csv.file == nullptr) throw capture::MediaWriteError(dir + "/" + name + ".csv: cannot create");
        std::fputs("frame,utc\n", csv.file);
      }
      video->write(image);
      video->flush();  // the frame is in the file before its row: a killed daemon leaves a bundle that replays
      if (std::fprintf(csv.file, "%d,%.6f\n", index++, f.utc_s) < 0 || std::fflush(csv.file) != 0) {
        throw capture::MediaWriteError(dir + "/" + name + ".csv: cannot write: " + std::strerror(errno));
      }
    }
    if (video) video->finish();  // the Matroska trailer
  }
};

}  // namespace

struct Recorder::Impl {
  std::string dir;
  capture::VideoCodec codec = capture::VideoCodec::ffvhuff;
  mutable std::mutex mutex;
  std::map<std::string, std::unique_ptr<StreamWriter>> streams;
  std::FILE* nmea = nullptr;
  std::unique_ptr<CsvFile> live_altitude, live_skyline, autopilot_attitude;
  bool closed = false;
  std::string error;
  /// A write failed (a full disk): the recording stops there, whole up to it; the session goes on.
  std::atomic<bool> failed{false};

  void fail(const std::string& what) {
    if (error.empty()) error = what;
    failed = true;
  }

  /// Writes one row (mutex held); the first failure is kept and stops the recording.
  void writeRow(std::unique_ptr<CsvFile>& file, const char* name, const char* header, const std::string& row) {
    if (closed || failed) return;
    try {
      if (!file) file = std::make_unique<CsvFile>(dir + "/live/" + name, header);
      file->writeLine(row);
    } catch (const std::exception& e) {
      fail(e.what());
    }
  }
};

std::string expandRecordDir(const std::string& pattern, double utc_s) {
  static const std::string kPlaceholder = "{utc}";
  std::string out = pattern;
  if (out.find(kPlaceholder) == std::string::npos) return out;
  const auto t = static_cast<std::time_t>(std::floor(utc_s));
  std::tm tm{};
  gmtime_r(&t, &tm);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", &tm);
  for (std::size_t at = out.find(kPlaceholder); at != std::string::npos; at = out.find(kPlaceholder, at)) {
    out.replace(at, kPlaceholder.size(), stamp);
    at += std::strlen(stamp);
  }
  return out;
}

Recorder::Recorder(const std::string& dir, const std::string& flight_yaml_text, capture::VideoCodec codec)
    : impl_(std::make_unique<Impl>()) {
  // Lossless or not a recording: replay must see exactly the pixels the daemon saw.
  if (codec != capture::VideoCodec::ffvhuff && codec != capture::VideoCodec::ffv1) {
    throw std::invalid_argument(std::string("recording: ") + capture::videoCodecName(codec) + " is not lossless");
  }
  impl_->dir = dir;
  impl_->codec = codec;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw std::runtime_error(dir + ": cannot create the recording directory: " + ec.message());
  if (std::filesystem::exists(dir + "/down.csv")) {
    throw std::runtime_error(dir + ": already holds a recording (down.csv); choose a new --record directory");
  }
  std::ofstream yaml(dir + "/flight.yaml");
  yaml << "# Camera parameters of this recorded session (a config fragment; SPEC section 8).\n" << flight_yaml_text;
  if (!yaml) throw std::runtime_error(dir + "/flight.yaml: cannot write");
  impl_->nmea = std::fopen((dir + "/gps.nmea").c_str(), "w");
  if (impl_->nmea == nullptr) throw std::runtime_error(dir + "/gps.nmea: cannot create");
  std::filesystem::create_directories(dir + "/live", ec);
  if (ec) throw std::runtime_error(dir + "/live: cannot create: " + ec.message());
  impl_->live_altitude = std::make_unique<CsvFile>(dir + "/live/altitude.csv", kAltitudeHeader);
}

Recorder::~Recorder() { close(); }

void Recorder::pushFrame(const std::string& stream, const core::Frame& frame, bool luma_only) {
  StreamWriter* w = nullptr;
  {
    std::lock_guard lock(impl_->mutex);
    if (impl_->closed) return;
    auto& slot = impl_->streams[stream];
    if (!slot) {
      slot = std::make_unique<StreamWriter>();
      slot->name = stream;
      slot->dir = impl_->dir;
      slot->codec = impl_->codec;
      slot->luma_only = luma_only;
      slot->failed = &impl_->failed;
      slot->worker = std::thread([s = slot.get()] { s->run(); });
    }
    w = slot.get();
  }
  {
    std::lock_guard lock(w->mutex);
    if (impl_->failed || w->queue.size() >= kMaxQueued) {
      ++w->dropped;
      return;
    }
    w->queue.push_back(frame);
  }
  w->changed.notify_one();
}

void Recorder::pushNmea(const std::string& sentence) {
  std::lock_guard lock(impl_->mutex);
  if (impl_->closed || impl_->failed || impl_->nmea == nullptr) return;
  if (std::fputs(sentence.c_str(), impl_->nmea) < 0 || std::fputs("\r\n", impl_->nmea) < 0 ||
      std::fflush(impl_->nmea) != 0) {
    impl_->fail(impl_->dir + "/gps.nmea: cannot write: " + std::strerror(errno));
  }
}

void Recorder::pushAltitude(int frame, const altitude::AltitudeSample& sample) {
  const std::string row = altitudeRow(frame, sample);
  std::lock_guard lock(impl_->mutex);
  impl_->writeRow(impl_->live_altitude, "altitude.csv", kAltitudeHeader, row);
}

void Recorder::pushSkyline(const session::SkylineSample& sample) {
  const std::string row = skylineRow(sample);
  std::lock_guard lock(impl_->mutex);
  impl_->writeRow(impl_->live_skyline, "skyline.csv", kSkylineHeader, row);
}

void Recorder::pushAutopilotAttitude(const mavlink::Attitude& attitude, double utc_s, double receive_utc_s) {
  const std::string row = autopilotAttitudeRow(attitude, utc_s, receive_utc_s);
  std::lock_guard lock(impl_->mutex);
  Impl& m = *impl_;
  if (m.closed || m.failed) return;
  try {
    // An input of the flight, as gps.nmea is: beside it, not among live/'s results.
    if (!m.autopilot_attitude) {
      m.autopilot_attitude = std::make_unique<CsvFile>(m.dir + "/" + kAutopilotAttitudeFile, kAutopilotAttitudeHeader);
    }
    m.autopilot_attitude->writeLine(row);
  } catch (const std::exception& e) {
    m.fail(e.what());
  }
}

void Recorder::close() noexcept {
  std::map<std::string, std::unique_ptr<StreamWriter>> streams;
  {
    std::lock_guard lock(impl_->mutex);
    if (impl_->closed) return;
    impl_->closed = true;
    streams.swap(impl_->streams);
    if (impl_->nmea != nullptr) std::fclose(impl_->nmea);
    impl_->nmea = nullptr;
    impl_->live_altitude.reset();
    impl_->live_skyline.reset();
    impl_->autopilot_attitude.reset();
  }
  for (auto& [name, w] : streams) {
    {
      std::lock_guard lock(w->mutex);
      w->closing = true;
    }
    w->changed.notify_one();
    if (w->worker.joinable()) w->worker.join();
    std::lock_guard lock(impl_->mutex);
    if (impl_->error.empty()) impl_->error = w->error;
    impl_->streams[name] = std::move(w);  // keep the counters readable
  }
}

std::uint64_t Recorder::dropped(const std::string& stream) const {
  std::lock_guard lock(impl_->mutex);
  auto it = impl_->streams.find(stream);
  if (it == impl_->streams.end()) return 0;
  std::lock_guard lock2(it->second->mutex);
  return it->second->dropped;
}

std::string Recorder::error() const {
  std::lock_guard lock(impl_->mutex);
  if (!impl_->error.empty()) return impl_->error;
  for (const auto& [name, w] : impl_->streams) {
    std::lock_guard lock2(w->mutex);
    if (!w->error.empty()) return w->error;
  }
  return {};
}

const std::string& Recorder::dir() const { return impl_->dir; }

}  // namespace monoalt::runtime
