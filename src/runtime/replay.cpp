// Replay: bundle -> pipeline -> telemetry, deterministic frame by frame.
#include "monoalt/runtime/replay.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <future>
#include <limits>
#include <optional>
#include <sstream>

#include <spdlog/spdlog.h>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/capture/frame_source.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "monoalt/capture/prefetch_source.hpp"
#include "monoalt/core/statistics.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/mavlink_link.hpp"
#include "monoalt/runtime/parts_pool.hpp"
#include "monoalt/runtime/replay_report.hpp"
#include "monoalt/runtime/text_file.hpp"
#include "monoalt/session/flight_session.hpp"
#include "monoalt/runtime/telemetry.hpp"
#include "monoalt/runtime/time_overlap.hpp"
#include "monoalt/runtime/truth.hpp"
#include "monoalt/ui/overlay.hpp"
#include "monoalt/ui/plot.hpp"
#include "monoalt/vision/direction.hpp"

namespace monoalt::runtime {
namespace fs = std::filesystem;

ErrorStats errorStats(std::vector<double> v) {
  ErrorStats s;
  s.count = v.size();
  if (v.empty()) {
    s.median = s.p95 = s.max = core::kNaN;
    return s;
  }
  std::sort(v.begin(), v.end());
  s.median = core::sortedQuantile(v, 0.5);
  s.p95 = core::sortedQuantile(v, 0.95);
  s.max = v.back();
  return s;
}

namespace {

/// One camera stream read ahead by one frame, so that two streams can be merged in time order.
class StreamCursor {
public:
  /// Starts decoding; the first frame is there after the first advance().
  explicit StreamCursor(std::unique_ptr<capture::VideoFileSource> video)
      : count_(video->frameCount()), span_(spanOf(video->frameTimes())), source_(std::move(video)) {}
  [[nodiscard]] bool has() const { return has_; }
  [[nodiscard]] const core::Frame& frame() const { return frame_; }
  [[nodiscard]] std::size_t count() const { return count_; }
  [[nodiscard]] const TimeSpan& span() const { return span_; }  ///< of all its frames
  /// Reads the next frame; a capture fault propagates as CaptureError.
  void advance() { has_ = source_.next(frame_); }

private:
  std::size_t count_;
  TimeSpan span_;
  capture::PrefetchSource source_;
  core::Frame frame_;
  bool has_ = false;
};

/// A video writer for the overlay: H.264 when this FFmpeg build has an encoder, else MJPEG.
std::optional<capture::VideoFileWriter> openOverlayWriter(const std::string& path, cv::Size size,
                                                          std::vector<std::string>& warnings) {
  const double fps = 30000.0 / 1001.0;
  std::string why;
  for (const capture::VideoCodec codec : {capture::VideoCodec::h264, capture::VideoCodec::mjpeg}) {
    try {
      return capture::VideoFileWriter(path, codec, fps, size, true);
    } catch (const capture::MediaWriteError& e) {
      why = e.what();
    }
  }
  warnings.push_back(why + ": no overlay video");
  return std::nullopt;
}


/// The files a bundle must have; half of a forward camera is a broken bundle, not a missing one.
void checkBundle(const FlightBundle& bundle) {
  if (!fs::is_directory(bundle.dir)) throw std::runtime_error(bundle.dir + ": no such flight bundle directory");
  for (const char* required : {"down.mkv", "down.csv", "gps.nmea"}) {
    if (!fs::exists(bundle.path(required))) {
      throw std::runtime_error(bundle.path(required) + ": missing from the flight bundle");
    }
  }
  const bool has_forward_video = fs::exists(bundle.path("forward.mkv"));
  const bool has_forward_csv = fs::exists(bundle.path("forward.csv"));
  if (has_forward_video != has_forward_csv) {
    throw std::runtime_error(has_forward_video
                                 ? bundle.path("forward.mkv") + ": forward video without its frames CSV forward.csv"
                                 : bundle.path("forward.csv") + ": forward frames CSV without its video forward.mkv");
  }
}

/// One warning per kind of implausible epoch, naming the first one's line and the setting.
void warnImplausible(const std::string& path, const gps::NmeaLog& log) {
  struct Kind {
    gps::Implausible kind;
    const char* name;
    const char* key;
  };
  for (const Kind& k :
       {Kind{gps::Implausible::speed, "speed", "gps.max_speed_mps"},
        Kind{gps::Implausible::acceleration, "acceleration", "gps.max_accel_mps2"},
        Kind{gps::Implausible::position_jump, "position jump", "gps.max_speed_mps, gps.jump_margin_m"}}) {
    const gps::ImplausibleEpochs& e = log.rejectedFor(k.kind);
    if (e.count == 0) continue;
    spdlog::warn("{}:{}: {} ({}): {} GPS epoch{} rejected as implausible {}", path, e.first.line, e.first.what, k.key,
                 e.count, e.count == 1 ? "" : "s", k.name);
  }
}

/// The bundle's NMEA log, its bad sentences and a log without fixes reported as warnings. A log
/// without any date (GGA only) is dated from the frames' UTC `frames_utc_s`.
gps::NmeaLog readLog(const FlightBundle& bundle, const Settings& settings, double frames_utc_s,
                     ReplaySummary& summary) {
  gps::NmeaParams params;
  params.plausibility = settings.gps_plausibility;
  params.frames_utc_s = frames_utc_s;
  gps::NmeaLog log = gps::parseNmea(readTextFile(bundle.path("gps.nmea"), "NMEA log"), params);
  if (log.dated_by == gps::DateSource::frames && !log.fixes.empty()) {
    spdlog::warn("{}: no date in the log (no RMC or ZDA sentence): its fixes are dated {} from the frames' UTC",
                 bundle.path("gps.nmea"), core::isoUtc(log.fixes.front().utc_s).substr(0, 10));
  }
  warnImplausible(bundle.path("gps.nmea"), log);
  summary.nmea = log.stats;
  summary.gps_fixes = log.fixes.size();
  if (log.stats.rejected() > 0) {
    std::ostringstream w;
    w << bundle.path("gps.nmea") << ": " << log.stats.rejected() << " bad sentences skipped";
    if (!log.issues.empty()) w << " (first: line " << log.issues.front().line << ": " << log.issues.front().what << ")";
    summary.warnings.push_back(w.str());
  }
  if (log.fixes.empty()) {
    summary.warnings.push_back(bundle.path("gps.nmea") + ": no usable GPS fix: no altitude can be computed");
  }
  return log;
}

/// Both camera streams, decoding ahead on their own threads.
struct BundleStreams {
  std::unique_ptr<StreamCursor> down;
  std::unique_ptr<StreamCursor> forward;  ///< null: no forward camera in the bundle
};

BundleStreams openStreams(const FlightBundle& bundle, const ReplayOptions& options) {
  // The downward pipeline reads only the luma, so its frames come as luma, converted on the
  // decoding thread (the same grey it would take from the BGR frame); the overlay wants them in
  // colour. The forward camera's skyline uses colour.
  capture::VideoReadOptions down_read;
  down_read.luma = !options.overlay;
  down_read.decoder_threads = options.decoder_threads;
  capture::VideoReadOptions forward_read;
  forward_read.decoder_threads = options.decoder_threads;
  // Opening a video (FFmpeg probes it) and its first frames take tens of milliseconds: the forward
  // stream opens on another thread meanwhile, and both decode before either is waited for.
  std::future<std::unique_ptr<capture::VideoFileSource>> forward_video;
  if (fs::exists(bundle.path("forward.mkv"))) {
    forward_video = std::async(std::launch::async, [&] {
      return std::make_unique<capture::VideoFileSource>(bundle.path("forward.mkv"), bundle.path("forward.csv"),
                                                        forward_read);
    });
  }
  BundleStreams streams;
  streams.down = std::make_unique<StreamCursor>(
      std::make_unique<capture::VideoFileSource>(bundle.path("down.mkv"), bundle.path("down.csv"), down_read));
  if (forward_video.valid()) streams.forward = std::make_unique<StreamCursor>(forward_video.get());
  streams.down->advance();
  if (streams.forward) streams.forward->advance();
  return streams;
}

/// The camera keys with the size of the videos' first frames (a bundle without flight.yaml, a
/// config written for another camera), each disagreement a warning.
Settings effectiveSettings(const Settings& settings, const BundleStreams& streams, const FlightBundle& bundle,
                           std::vector<std::string>& warnings) {
  Settings effective = settings;
  auto follow = [&](const StreamCursor* cursor, CameraSettings& camera, const char* video, const char* keys) {
    if (cursor == nullptr || !cursor->has()) return;
    const cv::Mat& image = cursor->frame().image;
    if (image.cols == camera.width && image.rows == camera.height) return;
    std::ostringstream w;
    w << bundle.path(video) << ": video is " << image.cols << "x" << image.rows << " but " << keys << " say "
      << camera.width << "x" << camera.height << ": using the video's size";
    warnings.push_back(w.str());
    camera.width = image.cols;
    camera.height = image.rows;
  };
  follow(streams.down.get(), effective.down, "down.mkv", "down.width/height");
  follow(streams.forward.get(), effective.forward, "forward.mkv", "forward.width/height");
  effective.finalise();  // an unset principal point follows the size
  return effective;
}

/// What replay writes as the session measures: the telemetry rows and a control tick per frame,
/// the summary's statistics against the truth, the overlay video and the plot's series.
class ReplayWriter final : public session::SessionListener {
public:
  ReplayWriter(session::FlightSession& session, const Settings& settings, const Settings& effective,
               const ReplayOptions& options, const BundleStreams& streams, double t0, ReplaySummary& summary)
      : session_(session),
        effective_(effective),
        options_(options),
        summary_(summary),
        has_forward_(streams.forward != nullptr),
        down_count_(streams.down->count()),
        forward_count_(has_forward_ ? streams.forward->count() : 0),
        vertical_(settings.attitude.control_height == AttitudeSettings::ControlHeight::vertical),
        target_altitude_m_(settings.control.pitch.target_altitude_m),
        t0_(t0),
        altitude_csv_(options.out_dir + "/altitude.csv", kAltitudeHeader),
        control_csv_(options.out_dir + "/control.csv", kControlHeader) {
    const FlightBundle& bundle = options.bundle;
    if (has_forward_) skyline_csv_.emplace(options.out_dir + "/skyline.csv", kSkylineHeader);
    truth_ = loadTruth(bundle.path("truth.csv"));
    if (has_forward_) forward_truth_ = loadTruth(bundle.path("forward_truth.csv"));
    summary.has_truth = truth_.has_value();
    summary.has_forward_truth = forward_truth_.has_value();
    if (options.overlay) {
      const cv::Size size(effective.down.width + (has_forward_ ? effective.forward.width : 0),
                          std::max(effective.down.height, has_forward_ ? effective.forward.height : 0));
      overlay_ = openOverlayWriter(options.out_dir + "/overlay.mkv", size, summary.warnings);
    }
  }

  void altitudeMeasured(const core::Frame& frame, const altitude::AltitudeSample& s,
                        const vision::MotionField& motion) override {
    altitude_csv_.writeLine(altitudeRow(frame.index, s));
    ++summary_.frames;
    if (frame.index > 0) ++summary_.pairs;
    if (std::isnan(first_utc_)) first_utc_ = frame.utc_s;
    last_utc_ = frame.utc_s;
    const control::ControlOutput out = tick(frame.utc_s);
    down_t_.push_back(frame.utc_s - t0_);
    raw_.push_back(s.altitude_raw_m);
    filt_.push_back(s.altitude_m);
    if (s.valid) {
      ++summary_.valid;
      valid_alt_.push_back(s.altitude_raw_m);
    } else if (frame.index > 0) {
      ++summary_.invalid_reasons[s.reason.substr(0, s.reason.find(" ("))];
    }
    if (truth_) scoreAltitude(frame.index, s);
    if (options_.report) keepDownStill(frame, s, motion);
    if (overlay_) drawDown(frame, s, motion, out);
  }

  void skylineMeasured(const core::Frame& frame, const session::SkylineSample& k) override {
    skyline_csv_->writeLine(skylineRow(k));
    ++summary_.forward_frames;
    const vision::SkylineResult& r = k.result;
    if (r.valid) {
      ++summary_.skyline_valid;
      all_roll_.push_back(r.roll_deg);
    } else {
      ++summary_.skyline_invalid[session::skylineReason(k)];
    }
    tick(frame.utc_s);
    fwd_t_.push_back(frame.utc_s - t0_);
    roll_.push_back(r.valid ? r.roll_deg : core::kNaN);
    if (forward_truth_) {
      const double roll_true = forward_truth_->get(frame.index, "roll_true_deg");
      roll_truth_.push_back(roll_true);
      if (r.valid && std::isfinite(roll_true)) err_roll_.push_back(std::abs(r.roll_deg - roll_true));
      const double offset_true = forward_truth_->get(frame.index, "horizon_offset_true_px");
      if (r.valid && std::isfinite(offset_true)) err_offset_.push_back(std::abs(r.horizon_offset_px - offset_true));
    }
    if (options_.report && isStillFrame(frame.index, forward_count_, 1)) {
      forward_stills_.push_back(forwardStill(frame, r, effective_.forward.principal_point_px, fwd_t_.back()));
    }
    if (overlay_) {
      forward_overlay_ = ui::toBgr(frame.image);
      ui::drawSkyline(forward_overlay_, r, effective_.forward.principal_point_px);
    }
  }

  /// The overlay closed, the summary's statistics, the plot.
  void finish() {
    if (overlay_) {
      try {
        overlay_->finish();
      } catch (const capture::MediaWriteError& e) {
        summary_.warnings.push_back(e.what());
      }
    }
    summary_.seconds = std::isfinite(first_utc_) ? last_utc_ - first_utc_ : 0.0;
    if (!valid_alt_.empty()) {
      std::sort(valid_alt_.begin(), valid_alt_.end());
      summary_.altitude_median_m = core::sortedQuantile(valid_alt_, 0.5);
      summary_.altitude_min_m = valid_alt_.front();
      summary_.altitude_max_m = valid_alt_.back();
    }
    if (!all_roll_.empty()) {
      std::sort(all_roll_.begin(), all_roll_.end());
      summary_.roll_median_deg = core::sortedQuantile(all_roll_, 0.5);
      summary_.roll_min_deg = all_roll_.front();
      summary_.roll_max_deg = all_roll_.back();
    }
    summary_.altitude_raw_err_pct = errorStats(err_raw_);
    summary_.altitude_filt_err_pct = errorStats(err_filt_);
    summary_.direction_err_deg = errorStats(err_dir_);
    summary_.speed_err_pct = errorStats(err_speed_);
    summary_.disparity_err_pct = errorStats(err_disp_);
    summary_.roll_err_deg = errorStats(err_roll_);
    summary_.offset_err_px = errorStats(err_offset_);
    if (options_.plot) ui::writePlot(options_.out_dir + "/altitude.png", plotPanels());
    if (options_.report) writeReport();
  }

private:
  std::optional<TruthTable> loadTruth(const std::string& path) {
    std::string warning;
    std::optional<TruthTable> t = readTruthCsv(path, warning);
    if (!warning.empty()) summary_.warnings.push_back(warning);
    return t;
  }

  /// A control tick per frame of either camera, at its time: the rows of control.csv.
  control::ControlOutput tick(double utc_s) {
    const control::ControlOutput out = session_.tick(utc_s);
    control_csv_.writeLine(controlRow(out, vertical_ ? "vertical" : "depth"));
    ++summary_.control_ticks;
    tick_t_.push_back(out.utc_s - t0_);
    pitch_v_.push_back(out.pitch_v);
    roll_v_.push_back(out.roll_v);
    return out;
  }

  void scoreAltitude(int frame, const altitude::AltitudeSample& s) {
    const double h_true = truth_->get(frame, "altitude_true_m");
    truth_alt_.push_back(h_true);
    const bool scored = s.valid && std::isfinite(h_true);
    signed_err_raw_.push_back(scored ? 100.0 * (s.altitude_raw_m - h_true) / h_true : core::kNaN);
    signed_err_filt_.push_back(scored ? 100.0 * (s.altitude_m - h_true) / h_true : core::kNaN);
    if (!scored) return;
    err_raw_.push_back(100.0 * std::abs(s.altitude_raw_m - h_true) / h_true);
    err_filt_.push_back(100.0 * std::abs(s.altitude_m - h_true) / h_true);
    const double dir_true = truth_->get(frame, "direction_true_deg");
    if (std::isfinite(dir_true)) err_dir_.push_back(vision::angularDistanceDeg(s.direction_deg, dir_true));
    const double v_true = truth_->get(frame, "speed_true_mps");
    if (std::isfinite(v_true)) err_speed_.push_back(100.0 * std::abs(s.speed_mps - v_true) / v_true);
    const double d_true = truth_->get(frame, "disparity_true_px");
    if (std::isfinite(d_true)) err_disp_.push_back(100.0 * std::abs(s.disparity_px - d_true) / d_true);
  }

  /// The downward frame with its vectors, beside the latest forward frame with its skyline.
  void drawDown(const core::Frame& frame, const altitude::AltitudeSample& s, const vision::MotionField& motion,
                const control::ControlOutput& out) {
    cv::Mat left = ui::toBgr(frame.image);
    ui::drawMotionField(left, motion, vision::rowScale(effective_.motion.field));
    char text[200];
    std::snprintf(text, sizeof text, "down %d  %s  alt %s m  pitch %.3f V  roll %.3f V", frame.index,
                  control::modeName(out.mode), s.valid ? formatValue(s.altitude_m, 2).c_str() : "--", out.pitch_v,
                  out.roll_v);
    ui::drawLabel(left, text, {8, left.rows - 10}, cv::Scalar(255, 255, 255));
    if (!has_forward_) {
      writeOverlay(left);
      return;
    }
    cv::Mat canvas(std::max(left.rows, effective_.forward.height), left.cols + effective_.forward.width, CV_8UC3,
                   cv::Scalar::all(0));
    left.copyTo(canvas(cv::Rect(0, 0, left.cols, left.rows)));
    if (!forward_overlay_.empty() && forward_overlay_.cols == effective_.forward.width &&
        forward_overlay_.rows <= canvas.rows) {
      forward_overlay_.copyTo(canvas(cv::Rect(left.cols, 0, forward_overlay_.cols, forward_overlay_.rows)));
    }
    writeOverlay(canvas);
  }

  /// A video that cannot be written (a full disk) is a warning: the telemetry goes on.
  void writeOverlay(const cv::Mat& image) {
    try {
      overlay_->write(image);
    } catch (const capture::MediaWriteError& e) {
      summary_.warnings.push_back(std::string(e.what()) + ": overlay video stopped");
      overlay_.reset();
    }
  }

  /// The panels of altitude.png (altitude, roll, control voltages).
  [[nodiscard]] std::vector<ui::PlotPanel> plotPanels() const {
    std::vector<ui::PlotSeries> series;
    const std::vector<double> target(down_t_.size(), target_altitude_m_);
    series.push_back({"target", down_t_, target, {170, 170, 170}, false});
    if (truth_) series.push_back({"truth", down_t_, truth_alt_, {40, 160, 40}, false});
    series.push_back({"raw (eq. 3)", down_t_, raw_, {200, 120, 30}, true});
    series.push_back({"filtered", down_t_, filt_, {30, 30, 200}, false});
    std::vector<ui::PlotPanel> panels{
        {"Height above ground: " + options_.bundle.dir, "time (s)", "altitude (m)", series}};
    if (has_forward_) {
      std::vector<ui::PlotSeries> roll_series;
      if (forward_truth_) roll_series.push_back({"truth", fwd_t_, roll_truth_, {40, 160, 40}, false});
      roll_series.push_back({"skyline roll", fwd_t_, roll_, {200, 120, 30}, true});
      panels.push_back({"Roll from the forward camera's skyline", "time (s)", "roll (deg)", roll_series});
    }
    panels.push_back({std::string("Control outputs (") + (options_.manual_mode ? "MANUAL" : "AUTO") + ")",
                      "time (s)",
                      "volts",
                      {{"pitch (Table 1)", tick_t_, pitch_v_, {30, 30, 200}, false},
                       {"roll", tick_t_, roll_v_, {200, 120, 30}, false}}});
    return panels;
  }

  /// Evenly spread stills, and the first pair that was withheld (why is the interesting part).
  void keepDownStill(const core::Frame& frame, const altitude::AltitudeSample& s, const vision::MotionField& motion) {
    const bool first_withheld = !s.valid && frame.index > 0 && !withheld_still_;
    if (!first_withheld && !isStillFrame(frame.index, down_count_, 3)) return;
    withheld_still_ = withheld_still_ || first_withheld;
    const double truth_m = truth_ ? truth_alt_.back() : core::kNaN;
    down_stills_.push_back(downwardStill(frame, s, motion, vision::rowScale(effective_.motion.field), down_t_.back(),
                                         truth_m));
  }

  /// report.html: the PNG's panels, the altitude error against the truth, the stills.
  void writeReport() {
    std::vector<ui::PlotPanel> panels = plotPanels();
    if (truth_) {
      panels.insert(panels.begin() + 1,
                    ui::PlotPanel{"Altitude error against the truth (valid pairs)",
                                  "time (s)",
                                  "error (% of true altitude)",
                                  {{"raw (eq. 3)", down_t_, signed_err_raw_, {200, 120, 30}, true},
                                   {"filtered", down_t_, signed_err_filt_, {30, 30, 200}, false}}});
    }
    std::vector<ui::ReportStill> stills = std::move(down_stills_);
    for (ui::ReportStill& still : forward_stills_) stills.push_back(std::move(still));
    writeReplayReport(options_.out_dir + "/report.html", options_.bundle.dir, summary_, std::move(panels),
                      std::move(stills));
  }

  session::FlightSession& session_;
  const Settings& effective_;
  const ReplayOptions& options_;
  ReplaySummary& summary_;
  bool has_forward_;
  std::size_t down_count_, forward_count_;  ///< frames in each stream, to spread the report's stills
  bool vertical_;
  double target_altitude_m_;
  double t0_;  ///< plot time origin: the first downward frame
  CsvFile altitude_csv_, control_csv_;
  std::optional<CsvFile> skyline_csv_;
  std::optional<TruthTable> truth_, forward_truth_;
  std::optional<capture::VideoFileWriter> overlay_;
  cv::Mat forward_overlay_;  ///< the latest forward frame with its skyline, shown beside each downward one
  double first_utc_ = core::kNaN, last_utc_ = core::kNaN;
  std::vector<double> down_t_, raw_, filt_, truth_alt_, valid_alt_, tick_t_, pitch_v_, roll_v_;
  std::vector<double> fwd_t_, roll_, roll_truth_, all_roll_;
  std::vector<double> signed_err_raw_, signed_err_filt_;  ///< percent, NaN where not scored (the report's plot)
  std::vector<ui::ReportStill> down_stills_, forward_stills_;
  bool withheld_still_ = false;
  std::vector<double> err_raw_, err_filt_, err_dir_, err_speed_, err_disp_, err_roll_, err_offset_;
};

}  // namespace

ReplaySummary runReplay(const Settings& settings, const ReplayOptions& options) {
  const FlightBundle& bundle = options.bundle;
  checkBundle(bundle);
  fs::create_directories(options.out_dir);
  ReplaySummary summary;
  altitude::CalibrationTable calibration = loadCalibrationTable(settings);
  BundleStreams streams = openStreams(bundle, options);
  StreamCursor& down = *streams.down;
  StreamCursor* forward = streams.forward.get();
  const double first_frame_utc_s =
      down.has() ? down.frame().utc_s : (forward && forward->has() ? forward->frame().utc_s : core::kNaN);
  const gps::NmeaLog log = readLog(bundle, settings, first_frame_utc_s, summary);
  const std::string apart = timeOverlapProblem(spanOf(log.fixes), down.span());
  if (!apart.empty()) spdlog::warn("{}: {}", bundle.path("gps.nmea"), apart);
  summary.has_forward = forward != nullptr;
  const Settings effective = effectiveSettings(settings, streams, bundle, summary.warnings);

  // The recorded log is known ahead: the speed at a pair's mid-time interpolates between the
  // fixes around it.
  session::FlightSession session(effective, forward != nullptr, gps::GroundSpeedEstimator(log.fixes, settings.speed),
                                 std::move(calibration), makePartsExecutor(effective.motion.threads));
  if (!options.manual_mode) session.assumeAuto();
  const double t0 = std::isfinite(first_frame_utc_s) ? first_frame_utc_s : 0.0;
  ReplayWriter writer(session, settings, effective, options, streams, t0, summary);
  session.setListener(&writer);

  // down.attitude_compensation: mavlink: the autopilot's ATTITUDE as the daemon recorded it.
  std::optional<AutopilotAttitudeReplay> autopilot;
  if (effective.attitude.mode == session::AttitudeSettings::Mode::mavlink) {
    const std::string path = bundle.path(kAutopilotAttitudeFile);
    if (fs::exists(path)) {
      autopilot.emplace(readAutopilotAttitudeCsv(path));
    } else {
      summary.warnings.push_back(path + ": missing: every pair measured as with down.attitude_compensation: off");
    }
  }
  const std::size_t frame_total = down.count() + (forward ? forward->count() : 0);
  std::size_t frames_done = 0;
  try {
    // The streams merged by time (at equal times the downward frame first); the session holds a
    // downward frame until the forward frames its attitude needs are in.
    if (forward && !forward->has()) session.forwardEnded();
    while (down.has() || (forward && forward->has())) {
      if (forward && forward->has() && (!down.has() || forward->frame().utc_s < down.frame().utc_s)) {
        if (autopilot) autopilot->before(session, forward->frame().utc_s);
        session.onForwardFrame(forward->frame());
        forward->advance();
        if (!forward->has()) session.forwardEnded();
      } else {
        if (autopilot) autopilot->before(session, down.frame().utc_s);
        session.onDownFrame(down.frame());
        down.advance();
      }
      ++frames_done;
      if (options.progress && frames_done % 300 == 0) options.progress(frames_done, frame_total);
    }
  } catch (const capture::CaptureError& e) {
    summary.error = e.what();
  }
  if (autopilot) autopilot->rest(session);
  session.finish();  // frames read before a fault are measured too
  writer.finish();
  return summary;
}

std::string formatSummary(const ReplaySummary& s) {
  std::ostringstream o;
  o.setf(std::ios::fixed);
  o.precision(3);
  o << "frames            " << s.frames << " (" << s.pairs << " pairs, " << s.seconds << " s)\n";
  o << "valid altitude    " << s.valid << " of " << s.pairs << " pairs ("
    << (s.pairs ? 100.0 * double(s.valid) / double(s.pairs) : 0.0) << " %)\n";
  o << "gps               " << s.gps_fixes << " fixes, " << s.nmea.used << " sentences used, " << s.nmea.rejected()
    << " rejected";
  if (s.nmea.implausible > 0) o << ", " << s.nmea.implausible << " epochs implausible";
  o << "\n";
  if (s.valid > 0) {
    o << "altitude raw      median " << s.altitude_median_m << " m, min " << s.altitude_min_m << " m, max "
      << s.altitude_max_m << " m\n";
  }
  auto line = [&](const char* name, const ErrorStats& e, const char* unit) {
    o << name << "median " << e.median << unit << ", p95 " << e.p95 << unit << ", max " << e.max << unit << " (n="
      << e.count << ")\n";
  };
  if (s.has_truth) {
    line("err altitude raw  ", s.altitude_raw_err_pct, " %");
    line("err altitude filt ", s.altitude_filt_err_pct, " %");
    line("err disparity     ", s.disparity_err_pct, " %");
    line("err speed (gps)   ", s.speed_err_pct, " %");
    line("err direction     ", s.direction_err_deg, " deg");
  }
  for (const auto& [reason, count] : s.invalid_reasons) o << "no altitude       " << count << " pairs: " << reason << "\n";
  if (s.has_forward) {
    o << "valid skyline     " << s.skyline_valid << " of " << s.forward_frames << " forward frames ("
      << (s.forward_frames ? 100.0 * double(s.skyline_valid) / double(s.forward_frames) : 0.0) << " %)\n";
    if (s.skyline_valid > 0) {
      o << "roll              median " << s.roll_median_deg << " deg, min " << s.roll_min_deg << " deg, max "
        << s.roll_max_deg << " deg\n";
    }
    if (s.has_forward_truth) {
      line("err roll          ", s.roll_err_deg, " deg");
      if (s.offset_err_px.count > 0) line("err horizon offs  ", s.offset_err_px, " px");
    }
    for (const auto& [status, count] : s.skyline_invalid) o << "no skyline        " << count << " frames: " << status << "\n";
  } else {
    o << "forward camera    none in this bundle: roll held neutral\n";
  }
  return o.str();
}

}  // namespace monoalt::runtime
