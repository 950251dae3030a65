// Replay: bundle -> pipeline -> telemetry, deterministic frame by frame.
#include "monoalt/runtime/replay.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <limits>
#include <optional>
#include <sstream>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/capture/frame_source.hpp"
#include "monoalt/capture/media_writer.hpp"
#include "monoalt/capture/prefetch_source.hpp"
#include "monoalt/core/statistics.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/downward_pipeline.hpp"
#include "monoalt/runtime/forward_pipeline.hpp"
#include "monoalt/runtime/telemetry.hpp"
#include "monoalt/runtime/truth.hpp"
#include "monoalt/ui/overlay.hpp"
#include "monoalt/ui/plot.hpp"
#include "monoalt/vision/direction.hpp"

namespace monoalt::runtime {
namespace fs = std::filesystem;

namespace {

std::string readWholeFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read " + what);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

}  // namespace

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
      : count_(video->frameCount()), source_(std::move(video)) {}
  [[nodiscard]] bool has() const { return has_; }
  [[nodiscard]] const core::Frame& frame() const { return frame_; }
  [[nodiscard]] std::size_t count() const { return count_; }
  /// Reads the next frame; a capture fault propagates as CaptureError.
  void advance() { has_ = source_.next(frame_); }

private:
  std::size_t count_;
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

}  // namespace

ReplaySummary runReplay(const Settings& settings, const ReplayOptions& options) {
  const FlightBundle& bundle = options.bundle;
  if (!fs::is_directory(bundle.dir)) throw std::runtime_error(bundle.dir + ": no such flight bundle directory");
  for (const char* required : {"down.mkv", "down.csv", "gps.nmea"}) {
    if (!fs::exists(bundle.path(required))) {
      throw std::runtime_error(bundle.path(required) + ": missing from the flight bundle");
    }
  }
  // The forward camera is optional, but half of it is a broken bundle, not a missing camera.
  const bool has_forward_video = fs::exists(bundle.path("forward.mkv"));
  const bool has_forward_csv = fs::exists(bundle.path("forward.csv"));
  if (has_forward_video != has_forward_csv) {
    throw std::runtime_error(has_forward_video
                                 ? bundle.path("forward.mkv") + ": forward video without its frames CSV forward.csv"
                                 : bundle.path("forward.csv") + ": forward frames CSV without its video forward.mkv");
  }
  fs::create_directories(options.out_dir);

  ReplaySummary summary;
  const gps::NmeaLog log = gps::parseNmea(readWholeFile(bundle.path("gps.nmea"), "NMEA log"));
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

  altitude::CalibrationTable calibration;
  if (!settings.calibration_table_path.empty()) {
    calibration = altitude::CalibrationTable::parseCsv(
        readWholeFile(settings.calibration_table_path, "calibration table"), settings.calibration_table_path);
  }

  // Each stream decodes on its own thread, the pipelines run on this one, in time order. The
  // downward pipeline reads only the luma, so its frames come as luma, converted on the decoding
  // thread (the same grey it would take from the BGR frame); the overlay wants them in colour.
  // The forward camera's skyline uses colour.
  capture::VideoReadOptions down_read;
  down_read.luma = !options.overlay;
  down_read.decoder_threads = options.decoder_threads;
  capture::VideoReadOptions forward_read;
  forward_read.decoder_threads = options.decoder_threads;
  // Opening a video (FFmpeg probes it) and its first frames take tens of milliseconds: the forward
  // stream opens on another thread meanwhile, and both decode before either is waited for.
  std::future<std::unique_ptr<capture::VideoFileSource>> forward_video;
  if (has_forward_video) {
    forward_video = std::async(std::launch::async, [&] {
      return std::make_unique<capture::VideoFileSource>(bundle.path("forward.mkv"), bundle.path("forward.csv"),
                                                        forward_read);
    });
  }
  StreamCursor down(
      std::make_unique<capture::VideoFileSource>(bundle.path("down.mkv"), bundle.path("down.csv"), down_read));
  std::optional<StreamCursor> forward;
  if (forward_video.valid()) forward.emplace(forward_video.get());
  down.advance();
  if (forward) forward->advance();
  summary.has_forward = forward.has_value();
  CsvFile altitude_csv(options.out_dir + "/altitude.csv", kAltitudeHeader);
  CsvFile control_csv(options.out_dir + "/control.csv", kControlHeader);
  std::optional<CsvFile> skyline_csv;
  if (forward) skyline_csv.emplace(options.out_dir + "/skyline.csv", kSkylineHeader);

  // The first frame tells the real image size; the camera keys may disagree (a bundle without
  // flight.yaml, a config written for another camera).
  Settings effective = settings;
  if (down.has() &&
      (down.frame().image.cols != settings.down.width || down.frame().image.rows != settings.down.height)) {
    std::ostringstream w;
    w << bundle.path("down.mkv") << ": video is " << down.frame().image.cols << "x" << down.frame().image.rows
      << " but down.width/height say " << settings.down.width << "x" << settings.down.height
      << ": using the video's size";
    summary.warnings.push_back(w.str());
    effective.down.width = down.frame().image.cols;
    effective.down.height = down.frame().image.rows;
  }
  if (forward && forward->has() &&
      (forward->frame().image.cols != settings.forward.width || forward->frame().image.rows != settings.forward.height)) {
    std::ostringstream w;
    w << bundle.path("forward.mkv") << ": video is " << forward->frame().image.cols << "x"
      << forward->frame().image.rows << " but forward.width/height say " << settings.forward.width << "x"
      << settings.forward.height << ": using the video's size";
    summary.warnings.push_back(w.str());
    effective.forward.width = forward->frame().image.cols;
    effective.forward.height = forward->frame().image.rows;
  }
  effective.finalise();  // an unset principal point follows the size
  DownwardPipeline pipeline(effective, gps::GroundSpeedEstimator(log.fixes, settings.speed), std::move(calibration));
  ForwardPipeline forward_pipeline(effective);
  control::Supervisor supervisor(settings.control);
  if (!options.manual_mode) supervisor.requestMode(control::Mode::automatic);

  auto loadTruth = [&](const char* name) {
    std::string warning;
    std::optional<TruthTable> t = readTruthCsv(bundle.path(name), warning);
    if (!warning.empty()) summary.warnings.push_back(warning);
    return t;
  };
  const std::optional<TruthTable> truth = loadTruth("truth.csv");
  const std::optional<TruthTable> forward_truth = forward ? loadTruth("forward_truth.csv") : std::nullopt;
  summary.has_truth = truth.has_value();
  summary.has_forward_truth = forward_truth.has_value();

  std::optional<capture::VideoFileWriter> overlay;
  if (options.overlay) {
    const cv::Size size(effective.down.width + (forward ? effective.forward.width : 0),
                        std::max(effective.down.height, forward ? effective.forward.height : 0));
    overlay = openOverlayWriter(options.out_dir + "/overlay.mkv", size, summary.warnings);
  }
  cv::Mat forward_overlay;  // the latest forward frame with its skyline, shown beside each downward one
  // A video that cannot be written (a full disk) is a warning: the telemetry goes on.
  auto writeOverlay = [&](const cv::Mat& image) {
    try {
      overlay->write(image);
    } catch (const capture::MediaWriteError& e) {
      summary.warnings.push_back(std::string(e.what()) + ": overlay video stopped");
      overlay.reset();
    }
  };

  // Plot series, against time since the first downward frame.
  const double t0 = down.has() ? down.frame().utc_s : (forward && forward->has() ? forward->frame().utc_s : 0.0);
  std::vector<double> down_t, raw, filt, truth_alt, valid_alt, tick_t, pitch_v, roll_v;
  std::vector<double> fwd_t, roll, roll_truth, all_roll;
  std::vector<double> err_raw, err_filt, err_dir, err_speed, err_disp, err_roll, err_offset;
  control::ControlInput input;
  const bool vertical = settings.attitude.control_height == AttitudeSettings::ControlHeight::vertical;
  const char* height_used = vertical ? "vertical" : "depth";
  vision::AttitudeHistory attitude(settings.attitude.smoothing);
  double last_tick_utc = -std::numeric_limits<double>::infinity();
  const std::size_t frame_total = down.count() + (forward ? forward->count() : 0);
  std::size_t frames_done = 0;
  double first_utc = core::kNaN, last_utc = core::kNaN;

  // Control ticks stay in time order: an altitude held back for the skyline is applied when the
  // fixes it waited for have come in.
  auto tick = [&](double utc_s) {
    utc_s = std::max(utc_s, last_tick_utc);
    last_tick_utc = utc_s;
    input.utc_s = utc_s;
    const control::ControlOutput out = supervisor.update(input);
    control_csv.writeLine(controlRow(out, height_used));
    ++summary.control_ticks;
    tick_t.push_back(utc_s - t0);
    pitch_v.push_back(out.pitch_v);
    roll_v.push_back(out.roll_v);
    return out;
  };

  auto processDown = [&](const core::Frame& frame) {
    const altitude::AltitudeSample s = pipeline.process(frame, forward ? &attitude : nullptr);
    altitude_csv.writeLine(altitudeRow(frame.index, s));
    ++summary.frames;
    if (frame.index > 0) ++summary.pairs;
    if (std::isnan(first_utc)) first_utc = frame.utc_s;
    last_utc = frame.utc_s;
    if (s.valid) {
      input.altitude_m = vertical ? s.height_m : s.altitude_m;
      input.altitude_utc_s = s.utc_s;
    }
    const control::ControlOutput out = tick(frame.utc_s);

    down_t.push_back(frame.utc_s - t0);
    raw.push_back(s.altitude_raw_m);
    filt.push_back(s.altitude_m);
    if (s.valid) {
      ++summary.valid;
      valid_alt.push_back(s.altitude_raw_m);
    } else if (frame.index > 0) {
      ++summary.invalid_reasons[s.reason.substr(0, s.reason.find(" ("))];
    }
    if (truth) {
      const double h_true = truth->get(frame.index, "altitude_true_m");
      truth_alt.push_back(h_true);
      if (s.valid && std::isfinite(h_true)) {
        err_raw.push_back(100.0 * std::abs(s.altitude_raw_m - h_true) / h_true);
        err_filt.push_back(100.0 * std::abs(s.altitude_m - h_true) / h_true);
        const double dir_true = truth->get(frame.index, "direction_true_deg");
        if (std::isfinite(dir_true)) err_dir.push_back(vision::angularDistanceDeg(s.direction_deg, dir_true));
        const double v_true = truth->get(frame.index, "speed_true_mps");
        if (std::isfinite(v_true)) err_speed.push_back(100.0 * std::abs(s.speed_mps - v_true) / v_true);
        const double d_true = truth->get(frame.index, "disparity_true_px");
        if (std::isfinite(d_true)) err_disp.push_back(100.0 * std::abs(s.disparity_px - d_true) / d_true);
      }
    }
    if (overlay) {
      cv::Mat left = ui::toBgr(frame.image);
      ui::drawMotionField(left, pipeline.motion(), vision::rowScale(effective.motion.field));
      char text[200];
      std::snprintf(text, sizeof text, "down %d  %s  alt %s m  pitch %.3f V  roll %.3f V", frame.index,
                    control::modeName(out.mode), s.valid ? formatValue(s.altitude_m, 2).c_str() : "--", out.pitch_v,
                    out.roll_v);
      ui::drawLabel(left, text, {8, left.rows - 10}, cv::Scalar(255, 255, 255));
      if (!forward) {
        writeOverlay(left);
      } else {
        cv::Mat canvas(std::max(left.rows, effective.forward.height), left.cols + effective.forward.width, CV_8UC3,
                       cv::Scalar::all(0));
        left.copyTo(canvas(cv::Rect(0, 0, left.cols, left.rows)));
        if (!forward_overlay.empty() && forward_overlay.cols == effective.forward.width &&
            forward_overlay.rows <= canvas.rows) {
          forward_overlay.copyTo(canvas(cv::Rect(left.cols, 0, forward_overlay.cols, forward_overlay.rows)));
        }
        writeOverlay(canvas);
      }
    }
  };

  auto processForward = [&](const core::Frame& frame) {
    const SkylineSample k = forward_pipeline.process(frame);
    skyline_csv->writeLine(skylineRow(k));
    ++summary.forward_frames;
    const vision::SkylineResult& r = k.result;
    if (r.valid) {
      ++summary.skyline_valid;
      input.roll_deg = r.roll_deg;
      input.roll_utc_s = k.field_utc_s;
      attitude.add(*skylineAttitude(k, effective.forward.focal_length_px, settings.attitude.forward_mount_pitch_deg));
      all_roll.push_back(r.roll_deg);
    } else {
      ++summary.skyline_invalid[k.unconfirmed ? "not confirmed by the frames before" : vision::skylineStatusName(r.status)];
    }
    tick(frame.utc_s);
    fwd_t.push_back(frame.utc_s - t0);
    roll.push_back(r.valid ? r.roll_deg : core::kNaN);
    if (forward_truth) {
      const double roll_true = forward_truth->get(frame.index, "roll_true_deg");
      roll_truth.push_back(roll_true);
      if (r.valid && std::isfinite(roll_true)) err_roll.push_back(std::abs(r.roll_deg - roll_true));
      const double offset_true = forward_truth->get(frame.index, "horizon_offset_true_px");
      if (r.valid && std::isfinite(offset_true)) err_offset.push_back(std::abs(r.horizon_offset_px - offset_true));
    }
    if (overlay) {
      forward_overlay = ui::toBgr(frame.image);
      ui::drawSkyline(forward_overlay, r, effective.forward.principal_point_px);
    }
  };

  try {
    // Merge the two streams by time; at equal times the downward frame goes first. With attitude
    // compensation a downward frame waits for the skyline fixes up to attitudeLag() after it.
    const double lag = forward ? pipeline.attitudeLag() : 0.0;
    while (down.has() || (forward && forward->has())) {
      const bool take_forward =
          forward && forward->has() &&
          (!down.has() || (lag > 0.0 ? forward->frame().utc_s <= down.frame().utc_s + lag
                                     : forward->frame().utc_s < down.frame().utc_s));
      if (take_forward) {
        processForward(forward->frame());
        forward->advance();
      } else {
        processDown(down.frame());
        down.advance();
      }
      ++frames_done;
      if (options.progress && frames_done % 300 == 0) options.progress(frames_done, frame_total);
    }
  } catch (const capture::CaptureError& e) {
    summary.error = e.what();
  }
  if (overlay) {
    try {
      overlay->finish();
    } catch (const capture::MediaWriteError& e) {
      summary.warnings.push_back(e.what());
    }
  }
  summary.seconds = std::isfinite(first_utc) ? last_utc - first_utc : 0.0;
  if (!valid_alt.empty()) {
    std::sort(valid_alt.begin(), valid_alt.end());
    summary.altitude_median_m = core::sortedQuantile(valid_alt, 0.5);
    summary.altitude_min_m = valid_alt.front();
    summary.altitude_max_m = valid_alt.back();
  }
  if (!all_roll.empty()) {
    std::sort(all_roll.begin(), all_roll.end());
    summary.roll_median_deg = core::sortedQuantile(all_roll, 0.5);
    summary.roll_min_deg = all_roll.front();
    summary.roll_max_deg = all_roll.back();
  }
  summary.altitude_raw_err_pct = errorStats(err_raw);
  summary.altitude_filt_err_pct = errorStats(err_filt);
  summary.direction_err_deg = errorStats(err_dir);
  summary.speed_err_pct = errorStats(err_speed);
  summary.disparity_err_pct = errorStats(err_disp);
  summary.roll_err_deg = errorStats(err_roll);
  summary.offset_err_px = errorStats(err_offset);

  if (options.plot) {
    std::vector<ui::PlotSeries> series;
    const std::vector<double> target(down_t.size(), settings.control.pitch.target_altitude_m);
    series.push_back({"target", down_t, target, {170, 170, 170}, false});
    if (truth) series.push_back({"truth", down_t, truth_alt, {40, 160, 40}, false});
    series.push_back({"raw (eq. 3)", down_t, raw, {200, 120, 30}, true});
    series.push_back({"filtered", down_t, filt, {30, 30, 200}, false});
    std::vector<ui::PlotPanel> panels{{"Height above ground: " + bundle.dir, "time (s)", "altitude (m)", series}};
    if (forward) {
      std::vector<ui::PlotSeries> roll_series;
      if (forward_truth) roll_series.push_back({"truth", fwd_t, roll_truth, {40, 160, 40}, false});
      roll_series.push_back({"skyline roll", fwd_t, roll, {200, 120, 30}, true});
      panels.push_back({"Roll from the forward camera's skyline", "time (s)", "roll (deg)", roll_series});
    }
    panels.push_back({std::string("Control outputs (") + (options.manual_mode ? "MANUAL" : "AUTO") + ")", "time (s)",
                      "volts",
                      {{"pitch (Table 1)", tick_t, pitch_v, {30, 30, 200}, false},
                       {"roll", tick_t, roll_v, {200, 120, 30}, false}}});
    ui::writePlot(options.out_dir + "/altitude.png", panels);
  }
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
    << " rejected\n";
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
  for (const auto& w : s.warnings) o << "warning: " << w << "\n";
  if (!s.error.empty()) o << "error: " << s.error << "\n";
  return o.str();
}

}  // namespace monoalt::runtime
