// The replay driver: runs a recorded (or simulated) flight bundle through the same pipeline and
// control laws as the daemon and writes telemetry, a plot and a summary.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "monoalt/gps/nmea.hpp"
#include "monoalt/runtime/settings.hpp"

namespace monoalt::runtime {

/// Paths of a flight bundle (SPEC section 8).
struct FlightBundle {
  std::string dir;
  [[nodiscard]] std::string path(const std::string& name) const { return dir + "/" + name; }
};

struct ReplayOptions {
  FlightBundle bundle;
  std::string out_dir;
  bool manual_mode = false;  ///< run the control laws as in MANUAL (default: AUTO)
  bool plot = true;
  bool report = true;        ///< write report.html: summary, withheld pairs, plots, overlay stills
  bool overlay = false;      ///< write overlay.mkv: both cameras with their detections drawn
  /// FFmpeg decoder threads per stream: 1 decodes on the stream's own thread only (SPEC section 9:
  /// decoding on one core, the pipelines on the other), 0 one per core (frame threads: more CPU in
  /// all for H.264). The outputs do not depend on it.
  int decoder_threads = 1;
  /// Called every few hundred frames with (frames done, frames total).
  std::function<void(std::size_t, std::size_t)> progress;
};

/// Statistics of |x| for a summary: median and 95th percentile (NaN when empty).
struct ErrorStats {
  std::size_t count = 0;
  double median = 0.0;
  double p95 = 0.0;
  double max = 0.0;
};
ErrorStats errorStats(std::vector<double> abs_values);

struct ReplaySummary {
  std::size_t frames = 0;
  std::size_t pairs = 0;
  std::size_t valid = 0;
  double altitude_median_m = 0.0, altitude_min_m = 0.0, altitude_max_m = 0.0;
  gps::NmeaStats nmea;
  std::size_t gps_fixes = 0;
  bool has_truth = false;
  ErrorStats altitude_raw_err_pct;   ///< |raw - truth| / truth, percent
  ErrorStats altitude_filt_err_pct;
  ErrorStats direction_err_deg;
  ErrorStats speed_err_pct;          ///< |GPS speed used - true speed| / true, percent
  ErrorStats disparity_err_pct;
  std::map<std::string, std::size_t> invalid_reasons;  ///< why pairs had no altitude, by kind
  std::vector<std::string> warnings;
  double seconds = 0.0;              ///< flight duration covered
  // The forward camera (skyline), when the bundle has one.
  bool has_forward = false;
  std::size_t forward_frames = 0;
  std::size_t skyline_valid = 0;
  std::map<std::string, std::size_t> skyline_invalid;  ///< why frames had no skyline, by status
  double roll_median_deg = 0.0, roll_min_deg = 0.0, roll_max_deg = 0.0;
  bool has_forward_truth = false;
  ErrorStats roll_err_deg;           ///< |roll - truth|
  ErrorStats offset_err_px;          ///< |horizon offset - truth|, where the truth has one
  std::size_t control_ticks = 0;     ///< rows of control.csv: one per frame of either camera
  std::string error;                 ///< a fatal error met part-way (outputs hold what came before)
};

/// Runs the replay. Throws std::runtime_error (one line, naming the file) for a bundle that cannot
/// be started; a fault part-way (e.g. truncated video) is reported in summary.error after every
/// frame before it has been written.
ReplaySummary runReplay(const Settings& settings, const ReplayOptions& options);

/// The human summary printed on stdout (the results; the warnings and the error are the caller's
/// to report on stderr).
std::string formatSummary(const ReplaySummary& s);

}  // namespace monoalt::runtime
