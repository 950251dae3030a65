// Ordinary recordings -> flight bundle: the pictures with their container times, the log as
// recorded, the cameras' flight.yaml.
#include "monoalt/runtime/importer.hpp"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/capture/recording_reader.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/runtime/telemetry.hpp"
#include "monoalt/runtime/text_file.hpp"
#include "monoalt/runtime/time_overlap.hpp"

namespace monoalt::runtime {
namespace fs = std::filesystem;

namespace {

/// Frames whose motion decides the field order (the first ones that moved, about 3 s).
constexpr std::size_t kFieldOrderFrames = 90;
/// Mean absolute grey difference below which a picture repeats the one before. A live analogue
/// camera's own noise is a few grey levels; an encoder's copy of a picture is under a tenth.
constexpr double kRepeatMeanDiff = 0.25;

/// What import wrote, removed again unless the import completes.
class WrittenFiles {
public:
  explicit WrittenFiles(std::string dir, bool created_dir) : dir_(std::move(dir)), created_dir_(created_dir) {}
  ~WrittenFiles() {
    if (done_) return;
    std::error_code ec;
    for (const std::string& f : files_) fs::remove(f, ec);
    if (created_dir_) fs::remove(dir_, ec);
  }
  WrittenFiles(const WrittenFiles&) = delete;
  WrittenFiles& operator=(const WrittenFiles&) = delete;
  std::string add(const std::string& name) {
    files_.push_back(dir_ + "/" + name);
    return files_.back();
  }
  void keep() { done_ = true; }

private:
  std::string dir_;
  bool created_dir_;
  std::vector<std::string> files_;
  bool done_ = false;
};

void warn(ImportReport& report, const std::string& line) {
  spdlog::warn("{}", line);
  report.warnings.push_back(line);
}

/// The camera keys a config sets for one stream.
struct ConfiguredCamera {
  std::optional<bool> interlaced;
  std::optional<std::string> field;  // "top" or "bottom"
};

ConfiguredCamera configuredCamera(const YAML::Node& root, const char* stream) {
  ConfiguredCamera c;
  const YAML::Node cam = root[stream];
  if (!cam || !cam.IsMap()) return c;
  if (cam["interlaced"]) c.interlaced = cam["interlaced"].as<bool>();
  if (cam["field"]) c.field = cam["field"].as<std::string>();
  return c;
}

/// One video read, re-encoded into the bundle, timed.
StreamImport importStream(const std::string& video, double start_utc_s, const std::string& start_from,
                          const std::string& mkv_path, const std::string& csv_path, std::size_t& pictures_read,
                          const std::function<void(std::size_t)>& progress, ImportReport& report) {
  capture::RecordingReader reader(video);
  StreamImport s;
  s.video = video;
  s.codec = reader.codecName();
  s.width = reader.size().width;
  s.height = reader.size().height;
  s.start_utc_s = start_utc_s;
  s.start_from = start_from;
  s.declared = reader.declaredFieldOrder();
  double rate = reader.nominalRate_fps();
  if (!(rate > 1.0 && rate < 1000.0)) {
    warn(report, video + ": no frame rate in the file: NTSC's 29.97 Hz assumed for pictures without a time");
    rate = 1.0 / core::kNtscFramePeriod_s;
  }
  capture::FrameTimer timer(1.0 / rate);
  capture::VideoFileWriter writer(mkv_path, capture::VideoCodec::ffv1, rate, {s.width, s.height}, true);
  std::vector<cv::Mat> motion_frames;
  cv::Mat bgr, grey, previous_grey;
  double pts_s = 0.0;
  while (reader.next(bgr, pts_s)) {
    progress(++pictures_read);
    if (bgr.cols != s.width || bgr.rows != s.height) {
      throw std::runtime_error(video + ": picture " + std::to_string(timer.stats().pictures) + " is " +
                               std::to_string(bgr.cols) + "x" + std::to_string(bgr.rows) + ", the video " +
                               std::to_string(s.width) + "x" + std::to_string(s.height));
    }
    cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
    const bool repeat = !previous_grey.empty() &&
                        cv::norm(grey, previous_grey, cv::NORM_L1) < kRepeatMeanDiff * static_cast<double>(grey.total());
    std::swap(grey, previous_grey);
    if (!timer.accept(pts_s, repeat)) continue;
    writer.write(bgr);
    if (motion_frames.size() < kFieldOrderFrames) motion_frames.push_back(previous_grey.clone());
  }
  writer.finish();
  const std::vector<double> utc = timer.utcTimes(start_utc_s);
  s.timing = timer.stats();
  if (utc.empty()) throw std::runtime_error(video + ": no picture could be decoded");
  CsvFile frames(csv_path, "frame,utc");
  for (std::size_t k = 0; k < utc.size(); ++k) frames.writeLine(std::to_string(k) + "," + formatValue(utc[k], 6));
  s.first_utc_s = utc.front();
  s.last_utc_s = utc.back();
  s.detected = capture::estimateFieldOrder(motion_frames);
  return s;
}

/// Decides the stream's field order: the config, else its motion, else the container, else NTSC's.
void chooseFieldOrder(StreamImport& s, const ConfiguredCamera& configured, ImportReport& report) {
  using capture::VideoFieldOrder;
  const VideoFieldOrder detected = s.detected.order;
  if (configured.interlaced.has_value() && (!*configured.interlaced || configured.field.has_value())) {
    s.used = !*configured.interlaced        ? VideoFieldOrder::progressive
             : *configured.field == "bottom" ? VideoFieldOrder::bottom_first
                                             : VideoFieldOrder::top_first;
    s.field_order_from = "the config";
    if (detected != VideoFieldOrder::unknown && detected != s.used) {
      warn(report, s.video + ": the config says " + capture::videoFieldOrderName(s.used) + " but the video's motion says " +
                       capture::videoFieldOrderName(detected) + " (field ratio " + formatValue(s.detected.ratio, 2) +
                       " over " + std::to_string(s.detected.pairs_used) + " frames): keeping the config's");
    }
    return;
  }
  if (detected != VideoFieldOrder::unknown) {
    s.used = detected;
    s.field_order_from = "the video's motion";
  } else if (s.declared != VideoFieldOrder::unknown) {
    s.used = s.declared;
    s.field_order_from = "the container";
  } else {
    s.used = VideoFieldOrder::top_first;
    s.field_order_from = "the default";
    warn(report, s.video + ": the field order cannot be told (the scene hardly moves, and the file does not say): "
                           "interlaced, top field first, assumed; set it in the config if it is not");
  }
  // The config said interlaced without the field: keep its interlacing, take the order found.
  if (configured.interlaced.value_or(false) && s.used == VideoFieldOrder::progressive) s.used = VideoFieldOrder::top_first;
}

void setCamera(YAML::Node root, const char* stream, const StreamImport& s) {
  YAML::Node cam = root[stream];
  cam["width"] = s.width;
  cam["height"] = s.height;
  cam["interlaced"] = s.used != capture::VideoFieldOrder::progressive;
  cam["field"] = s.used == capture::VideoFieldOrder::bottom_first ? "bottom" : "top";
  root[stream] = cam;
}

double chooseStart(const ImportOptions& o, const capture::RecordingReader& down, const gps::NmeaLog& log,
                   std::string& from, ImportReport& report) {
  if (!o.start_utc.empty()) {
    const std::optional<double> t = core::parseUtc(o.start_utc);
    if (!t) {
      throw ConfigError("--start-utc: cannot read \"" + o.start_utc +
                        "\": expected ISO 8601 UTC (2026-12-24T09:47:36.2Z) or seconds since 1970");
    }
    from = "--start-utc";
    return *t;
  }
  const std::string created = down.creationTime();
  if (!created.empty()) {
    if (const std::optional<double> t = core::parseUtc(created); t && *t > 0.0) {
      from = "the container's creation time";
      warn(report, o.down_video + ": frame times start at the file's creation time " + core::isoUtc(*t) +
                       " (give --start-utc if the recording started at another time)");
      return *t;
    }
  }
  if (!log.fixes.empty() && log.dated_by == gps::DateSource::sentences) {
    from = "the log's first fix";
    const double t = log.fixes.front().utc_s;
    warn(report, o.down_video + ": no start time in the file: frame times start at the log's first fix " +
                     core::isoUtc(t) + " (give --start-utc)");
    return t;
  }
  throw ConfigError(o.down_video + ": no start time in the file and no dated fix in " + o.nmea_log +
                    ": give --start-utc");
}

gps::NmeaLog parseLog(const std::string& text, double frames_utc_s) {
  gps::NmeaParams params;
  params.frames_utc_s = frames_utc_s;
  return gps::parseNmea(text, params);
}

void requireOverlap(const ImportOptions& o, const gps::NmeaLog& log, const TimeSpan& frames) {
  if (log.fixes.empty()) throw std::runtime_error(o.nmea_log + ": no usable GPS fix: the bundle could give no altitude");
  const std::string apart = timeOverlapProblem(spanOf(log.fixes), frames);
  if (!apart.empty()) throw std::runtime_error(o.nmea_log + " and " + o.down_video + ": " + apart);
}

}  // namespace

ImportReport importRecording(const ImportOptions& o) {
  ImportReport report;
  const std::function<void(std::size_t)> progress = o.progress ? o.progress : [](std::size_t) {};
  // The config first: a bad one is a usage error before anything is read or written.
  YAML::Node flight = YAML::Node(YAML::NodeType::Map);
  if (!o.config.empty()) {
    SettingsLoader loader;
    loader.addFile(o.config);
    (void)loader.load();
    for (const std::string& w : loader.warnings()) warn(report, w);
    flight = YAML::LoadFile(o.config);
    if (!flight.IsMap()) flight = YAML::Node(YAML::NodeType::Map);
  }
  const std::string nmea_text = readTextFile(o.nmea_log, "NMEA log");
  if (fs::exists(o.out_dir) && (!fs::is_directory(o.out_dir) || !fs::is_empty(o.out_dir))) {
    throw ConfigError(o.out_dir + ": exists and is not an empty directory: import writes a new bundle");
  }

  // The start, and a first look at the overlap from the container's duration.
  std::string start_from;
  double start_utc_s = 0.0;
  std::string down_created;  // the downward file's creation_time tag, for the forward video's start
  {
    const capture::RecordingReader down(o.down_video);
    down_created = down.creationTime();
    start_utc_s = chooseStart(o, down, parseLog(nmea_text, core::kNaN), start_from, report);
    const double duration = down.duration_s();
    if (std::isfinite(duration)) {
      requireOverlap(o, parseLog(nmea_text, start_utc_s), TimeSpan{start_utc_s, start_utc_s + duration});
    }
  }

  const bool created_dir = !fs::exists(o.out_dir);
  fs::create_directories(o.out_dir);
  WrittenFiles written(o.out_dir, created_dir);
  std::size_t pictures = 0;
  report.down = importStream(o.down_video, start_utc_s, start_from, written.add("down.mkv"), written.add("down.csv"),
                             pictures, progress, report);
  const gps::NmeaLog log = parseLog(nmea_text, report.down.first_utc_s);
  requireOverlap(o, log, TimeSpan{report.down.first_utc_s, report.down.last_utc_s});
  report.gps_fixes = log.fixes.size();
  chooseFieldOrder(report.down, configuredCamera(flight, "down"), report);
  setCamera(flight, "down", report.down);

  if (!o.forward_video.empty()) {
    // Both videos start together unless both files say when they began.
    double forward_start = start_utc_s;
    std::string forward_from = start_from;
    {
      const capture::RecordingReader fwd(o.forward_video);
      const std::optional<double> a = core::parseUtc(down_created);
      const std::optional<double> b = core::parseUtc(fwd.creationTime());
      if (a && b) {
        forward_start = start_utc_s + (*b - *a);
        forward_from = start_from + " and the files' creation times";
      } else {
        warn(report, o.forward_video + ": the videos' creation times are not both known: the forward video is taken "
                                       "to start with the downward one");
      }
    }
    report.has_forward = true;
    report.forward = importStream(o.forward_video, forward_start, forward_from, written.add("forward.mkv"),
                                  written.add("forward.csv"), pictures, progress, report);
    chooseFieldOrder(report.forward, configuredCamera(flight, "forward"), report);
    setCamera(flight, "forward", report.forward);
  }

  {
    const std::string path = written.add("gps.nmea");
    std::ofstream out(path, std::ios::binary);
    out << nmea_text;  // as recorded, byte for byte
    if (!out.flush()) throw std::runtime_error(path + ": cannot write");
  }
  {
    const std::string path = written.add("flight.yaml");
    std::ofstream out(path, std::ios::binary);
    YAML::Emitter yaml;
    yaml << flight;
    out << "# Cameras of this imported session (a config fragment; SPEC section 8), written by monoalt import"
        << (o.config.empty() ? "" : " from " + o.config) << ".\n"
        << yaml.c_str() << "\n";
    if (!out.flush()) throw std::runtime_error(path + ": cannot write");
  }
  if (!flight["down"]["focal_length_px"]) {
    warn(report, "down.focal_length_px is not in " + (o.config.empty() ? std::string("a config (no --config)") : o.config) +
                     ": replay takes the default 800 px; measure the camera for true altitudes (docs/operator_guide.md)");
  }
  written.keep();
  return report;
}

}  // namespace monoalt::runtime
