// report.html from a replay's summary, plot panels and overlay stills.
#include "monoalt/runtime/replay_report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

#include "monoalt/capture/media_writer.hpp"
#include "monoalt/ui/overlay.hpp"

namespace monoalt::runtime {
namespace {

std::string fixed(double v, int decimals, const char* unit = "") {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f%s", decimals, v, unit);
  return buf;
}

std::string share(std::size_t part, std::size_t whole) {
  return fixed(whole > 0 ? 100.0 * double(part) / double(whole) : 0.0, 1, " %");
}

std::string countOf(std::size_t part, std::size_t whole, const char* what) {
  return std::to_string(part) + " of " + std::to_string(whole) + " " + what + " (" + share(part, whole) + ")";
}

/// "median 0.338 %, p95 1.122 %, max 5.254 % (n=89)", as the stdout summary.
std::string stats(const ErrorStats& e, const char* unit) {
  if (e.count == 0) return "none (n=0)";
  return "median " + fixed(e.median, 3, unit) + ", p95 " + fixed(e.p95, 3, unit) + ", max " + fixed(e.max, 3, unit) +
         " (n=" + std::to_string(e.count) + ")";
}

void addTruthRows(const ReplaySummary& s, std::vector<std::vector<std::string>>& rows) {
  rows.push_back({"error altitude raw", stats(s.altitude_raw_err_pct, " %")});
  rows.push_back({"error altitude filtered", stats(s.altitude_filt_err_pct, " %")});
  rows.push_back({"error disparity", stats(s.disparity_err_pct, " %")});
  rows.push_back({"error speed (GPS)", stats(s.speed_err_pct, " %")});
  rows.push_back({"error direction", stats(s.direction_err_deg, " deg")});
}

void addForwardRows(const ReplaySummary& s, std::vector<std::vector<std::string>>& rows) {
  if (!s.has_forward) {
    rows.push_back({"forward camera", "none in this bundle: roll held neutral"});
    return;
  }
  rows.push_back({"valid skyline", countOf(s.skyline_valid, s.forward_frames, "forward frames")});
  if (s.skyline_valid > 0) {
    rows.push_back({"roll", "median " + fixed(s.roll_median_deg, 3, " deg") + ", min " +
                                fixed(s.roll_min_deg, 3, " deg") + ", max " + fixed(s.roll_max_deg, 3, " deg")});
  }
  if (s.has_forward_truth) {
    rows.push_back({"error roll", stats(s.roll_err_deg, " deg")});
    if (s.offset_err_px.count > 0) rows.push_back({"error horizon offset", stats(s.offset_err_px, " px")});
  }
}

/// A drawn frame at three quarters of its size (the page shows two side by side: nothing visible
/// is lost, and five stills stay under 2 MB), as a PNG.
ui::ReportStill still(const cv::Mat& drawn, std::string caption) {
  cv::Mat small;
  cv::resize(drawn, small, cv::Size(), 0.75, 0.75, cv::INTER_AREA);
  return {std::move(caption), capture::encodePng(small, "report still"), small.cols, small.rows};
}

}  // namespace

ui::ReportTable summaryTable(const ReplaySummary& s) {
  ui::ReportTable t{"summary", "Summary", {"quantity", "value"}, {}, ""};
  auto& rows = t.rows;
  rows.push_back({"frames", std::to_string(s.frames) + " downward (" + std::to_string(s.pairs) + " pairs, " +
                                fixed(s.seconds, 3, " s") + ")"});
  rows.push_back({"valid altitude", countOf(s.valid, s.pairs, "pairs")});
  std::string gps = std::to_string(s.gps_fixes) + " fixes, " + std::to_string(s.nmea.used) + " sentences used, " +
                    std::to_string(s.nmea.rejected()) + " rejected";
  if (s.nmea.implausible > 0) gps += ", " + std::to_string(s.nmea.implausible) + " epochs implausible";
  rows.push_back({"GPS", gps});
  if (s.valid > 0) {
    rows.push_back({"altitude raw", "median " + fixed(s.altitude_median_m, 3, " m") + ", min " +
                                        fixed(s.altitude_min_m, 3, " m") + ", max " +
                                        fixed(s.altitude_max_m, 3, " m")});
  }
  if (s.has_truth) addTruthRows(s, rows);
  addForwardRows(s, rows);
  rows.push_back({"control ticks", std::to_string(s.control_ticks) + " rows of control.csv"});
  if (!s.error.empty()) rows.push_back({"stopped early", s.error});
  return t;
}

ui::ReportTable withheldTable(const ReplaySummary& s) {
  ui::ReportTable t{"withheld", "Why pairs and frames were withheld", {"camera", "reason", "count", "share"}, {}, ""};
  for (const auto& [reason, count] : s.invalid_reasons) {
    t.rows.push_back({"downward pair (no altitude)", reason, std::to_string(count), share(count, s.pairs)});
  }
  for (const auto& [status, count] : s.skyline_invalid) {
    t.rows.push_back({"forward frame (no skyline)", status, std::to_string(count), share(count, s.forward_frames)});
  }
  t.when_empty =
      "None: every pair has an altitude" + std::string(s.has_forward ? " and every forward frame a skyline." : ".");
  return t;
}

bool isStillFrame(int index, std::size_t count, int stills) {
  for (int k = 1; k <= stills; ++k) {
    const auto pick = static_cast<int>(static_cast<double>(count) * k / (stills + 1));
    if (index == std::max(pick, 1)) return true;
  }
  return false;
}

ui::ReportStill downwardStill(const core::Frame& frame, const altitude::AltitudeSample& s,
                              const vision::MotionField& motion, int row_scale, double t_s, double truth_m) {
  cv::Mat bgr = ui::toBgr(frame.image);
  ui::drawMotionField(bgr, motion, row_scale);
  std::string caption = "Downward frame " + std::to_string(frame.index) + " at " + fixed(t_s, 2, " s") + ": ";
  if (s.valid) {
    caption += "altitude " + fixed(s.altitude_raw_m, 2, " m") + " raw, " + fixed(s.altitude_m, 2, " m") + " filtered";
    if (std::isfinite(truth_m)) caption += " (truth " + fixed(truth_m, 2, " m") + ")";
    caption += ", direction " + fixed(s.direction_deg, 1, " deg") + " from " + std::to_string(s.direction_blocks) +
               " direction vectors";
  } else {
    caption += "withheld: " + s.reason;
  }
  caption += "; " + std::to_string(motion.feature_blocks) + " feature blocks, " +
             std::to_string(motion.trusted_blocks) + " trusted.";
  return still(bgr, caption);
}

ui::ReportStill forwardStill(const core::Frame& frame, const vision::SkylineResult& r, cv::Point2d principal_point_px,
                             double t_s) {
  cv::Mat bgr = ui::toBgr(frame.image);
  ui::drawSkyline(bgr, r, principal_point_px);
  std::string caption = "Forward frame " + std::to_string(frame.index) + " at " + fixed(t_s, 2, " s") + ": ";
  caption += r.valid ? "roll " + fixed(r.roll_deg, 2, " deg") + ", horizon offset " +
                           fixed(r.horizon_offset_px, 1, " px") + ", confidence " + fixed(r.confidence, 2)
                     : std::string("no skyline (") + vision::skylineStatusName(r.status) + ")";
  return still(bgr, caption + ".");
}

void writeReplayReport(const std::string& path, const std::string& bundle_dir, const ReplaySummary& summary,
                       std::vector<ui::PlotPanel> plots, std::vector<ui::ReportStill> stills) {
  ui::HtmlReport report;
  report.title = "monoalt replay: " + bundle_dir;
  report.subtitle = summary.has_forward ? "Height above ground from the downward camera (eq. 3), roll from the forward "
                                          "camera's skyline, and the control voltages (Table 1), re-run from the "
                                          "flight bundle."
                                        : "Height above ground from the downward camera (eq. 3) and the control "
                                          "voltages (Table 1), re-run from the flight bundle (no forward camera).";
  report.tables = {summaryTable(summary), withheldTable(summary)};
  report.plots = std::move(plots);
  report.stills_note =
      "Downward blocks after the paper's figure 7: green = direction vectors (along theta_max), light green = other "
      "trusted vectors, red = matched but not trusted, grey = featureless (too few edge points); arrows are twice the "
      "motion.";
  if (summary.has_forward) report.stills_note += " Forward frames: the detected skyline in yellow.";
  report.stills = std::move(stills);
  const std::string html = ui::renderHtmlReport(report);
  std::ofstream out(path, std::ios::binary);
  out << html;
  out.close();
  if (!out) throw std::runtime_error(path + ": cannot write the report");
}

}  // namespace monoalt::runtime
