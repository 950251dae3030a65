// Replay: bundle -> pipeline -> telemetry, deterministic frame by frame.
#include "monoalt/runtime/replay.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/capture/frame_source.hpp"
#include "monoalt/capture/prefetch_source.hpp"
#include "monoalt/core/statistics.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/downward_pipeline.hpp"
#include "monoalt/runtime/telemetry.hpp"
#include "monoalt/runtime/truth.hpp"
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

ReplaySummary runReplay(const Settings& settings, const ReplayOptions& options) {
  const FlightBundle& bundle = options.bundle;
  if (!fs::is_directory(bundle.dir)) throw std::runtime_error(bundle.dir + ": no such flight bundle directory");
  for (const char* required : {"down.mkv", "down.csv", "gps.nmea"}) {
    if (!fs::exists(bundle.path(required))) {
      throw std::runtime_error(bundle.path(required) + ": missing from the flight bundle");
    }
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

  auto video = std::make_unique<capture::VideoFileSource>(bundle.path("down.mkv"), bundle.path("down.csv"));
  const std::size_t frame_count = video->frameCount();
  // Decoding runs on its own thread, the pipeline on this one; the frame order is unchanged.
  capture::PrefetchSource down(std::move(video));
  CsvFile altitude_csv(options.out_dir + "/altitude.csv", kAltitudeHeader);
  CsvFile control_csv(options.out_dir + "/control.csv", kControlHeader);

  // The first frame tells the real image size; the camera keys may disagree (a bundle without
  // flight.yaml, a config written for another camera).
  core::Frame frame;
  bool more = false;
  try {
    more = down.next(frame);
  } catch (const capture::CaptureError& e) {
    summary.error = e.what();
  }
  Settings effective = settings;
  if (more && (frame.image.cols != settings.down.width || frame.image.rows != settings.down.height)) {
    std::ostringstream w;
    w << bundle.path("down.mkv") << ": video is " << frame.image.cols << "x" << frame.image.rows
      << " but down.width/height say " << settings.down.width << "x" << settings.down.height
      << ": using the video's size";
    summary.warnings.push_back(w.str());
    effective.down.width = frame.image.cols;
    effective.down.height = frame.image.rows;
    effective.finalise();  // an unset principal point follows the size
  }
  DownwardPipeline pipeline(effective, gps::GroundSpeedEstimator(log.fixes, settings.speed), std::move(calibration));
  control::Supervisor supervisor(settings.control);
  if (!options.manual_mode) supervisor.requestMode(control::Mode::automatic);

  std::optional<TruthTable> truth;
  {
    std::string warning;
    truth = readTruthCsv(bundle.path("truth.csv"), warning);
    if (!warning.empty()) summary.warnings.push_back(warning);
  }
  summary.has_truth = truth.has_value();

  std::vector<double> frames, raw, filt, truth_alt, valid_alt, pitch_v, roll_v;
  std::vector<double> err_raw, err_filt, err_dir, err_speed, err_disp;
  control::ControlInput input;
  double first_utc = core::kNaN, last_utc = core::kNaN;
  try {
    for (; more; more = down.next(frame)) {
      const altitude::AltitudeSample s = pipeline.process(frame);
      altitude_csv.writeLine(altitudeRow(frame.index, s));
      ++summary.frames;
      if (frame.index > 0) ++summary.pairs;
      if (std::isnan(first_utc)) first_utc = frame.utc_s;
      last_utc = frame.utc_s;

      input.utc_s = frame.utc_s;
      if (s.valid) {
        input.altitude_m = s.altitude_m;
        input.altitude_utc_s = s.utc_s;
      }
      const control::ControlOutput out = supervisor.update(input);
      control_csv.writeLine(controlRow(out));
      pitch_v.push_back(out.pitch_v);
      roll_v.push_back(out.roll_v);

      frames.push_back(frame.index);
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
      if (options.progress && summary.frames % 300 == 0) options.progress(summary.frames, frame_count);
    }
  } catch (const capture::CaptureError& e) {
    summary.error = e.what();
  }
  summary.seconds = std::isfinite(first_utc) ? last_utc - first_utc : 0.0;
  if (!valid_alt.empty()) {
    std::sort(valid_alt.begin(), valid_alt.end());
    summary.altitude_median_m = core::sortedQuantile(valid_alt, 0.5);
    summary.altitude_min_m = valid_alt.front();
    summary.altitude_max_m = valid_alt.back();
  }
  summary.altitude_raw_err_pct = errorStats(err_raw);
  summary.altitude_filt_err_pct = errorStats(err_filt);
  summary.direction_err_deg = errorStats(err_dir);
  summary.speed_err_pct = errorStats(err_speed);
  summary.disparity_err_pct = errorStats(err_disp);

  if (options.plot) {
    std::vector<ui::PlotSeries> series;
    if (truth) series.push_back({"truth", frames, truth_alt, {40, 160, 40}, false});
    series.push_back({"raw (eq. 3)", frames, raw, {200, 120, 30}, true});
    series.push_back({"filtered", frames, filt, {30, 30, 200}, false});
    const std::vector<double> target(frames.size(), settings.control.pitch.target_altitude_m);
    series.insert(series.begin(), {"target", frames, target, {170, 170, 170}, false});
    ui::writePlot(options.out_dir + "/altitude.png",
                  {{"Height above ground: " + bundle.dir, "frame", "altitude (m)", series},
                   {std::string("Control outputs (") + (options.manual_mode ? "MANUAL" : "AUTO") + ")", "frame",
                    "volts",
                    {{"pitch (Table 1)", frames, pitch_v, {30, 30, 200}, false},
                     {"roll", frames, roll_v, {200, 120, 30}, false}}}});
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
  for (const auto& w : s.warnings) o << "warning: " << w << "\n";
  if (!s.error.empty()) o << "error: " << s.error << "\n";
  return o.str();
}

}  // namespace monoalt::runtime
