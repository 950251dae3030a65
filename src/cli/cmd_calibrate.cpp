// `monoalt calibrate`: camera matrix and lens distortion from a video of a chessboard.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/altitude/calibration_table.hpp"
#include "monoalt/calib/chessboard.hpp"
#include "monoalt/calib/distance_table.hpp"
#include "monoalt/capture/frame_source.hpp"
#include "monoalt/runtime/settings.hpp"
#include "monoalt/runtime/text_file.hpp"
#include "monoalt/ui/cv_gui.hpp"
#include "monoalt/vision/field.hpp"

namespace monoalt::cli {
namespace {

struct CalibrateArgs {
  std::string video, board, out, camera = "down", config, pairs;
  int every = 5;
  bool estimate_k3 = false;
  calib::ViewParams views;
};

std::string number(double v, const char* format = "%.6g") {
  char buf[40];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

/// The YAML fragment: dotted keys, so that it can be appended to a flight.yaml that already has a
/// `down:` mapping (a later key wins) as well as passed with --config.
std::string fragment(const CalibrateArgs& a, const calib::CalibrationResult& r, const std::string& report,
                     bool interlaced, vision::FieldParity field) {
  const std::string p = a.camera;
  const std::string px = "%.3f";
  std::ostringstream os;
  os << "# monoalt calibrate --video " << a.video << " --board " << a.board << "\n";
  std::istringstream lines(report);
  for (std::string line; std::getline(lines, line);) os << "# " << line << "\n";
  os << "# " << (interlaced ? std::string("corners found on the ") + (field == vision::FieldParity::top ? "top" : "bottom") +
                                  " field, their rows mapped to frame rows (2 r + " +
                                  (field == vision::FieldParity::top ? "0" : "1") + "): frame pixels"
                            : std::string("corners found on whole (progressive) frames: frame pixels"))
     << "\n";
  os << p << ".focal_length_px: " << number(0.5 * (r.fx_px + r.fy_px), px.c_str()) << "\n";
  os << p << ".principal_point_px: [" << number(r.cx_px, px.c_str()) << ", " << number(r.cy_px, px.c_str()) << "]\n";
  const std::string k = "[" + number(r.fx_px, px.c_str()) + ", 0, " + number(r.cx_px, px.c_str()) + ", 0, " +
                        number(r.fy_px, px.c_str()) + ", " + number(r.cy_px, px.c_str()) + ", 0, 0, 1]";
  std::string d = "[";
  for (std::size_t i = 0; i < r.dist.size(); ++i) d += (i ? ", " : "") + number(r.dist[i], "%.7g");
  d += "]";
  // Only the downward pipeline takes a lens model; the forward camera's is kept for the record.
  const std::string lens_prefix = p == "down" ? "" : "# (the forward pipeline does not undistort yet) ";
  os << lens_prefix << p << ".camera_matrix: " << k << "\n";
  os << lens_prefix << p << ".dist_coeffs: " << d << "\n";
  return os.str();
}

void writeResult(const std::string& path, const std::string& text, const char* what) {
  if (path.empty()) {
    std::cout << text << std::flush;
    return;
  }
  std::ofstream out(path);
  out << text;
  out.close();
  if (!out) throw std::runtime_error(path + ": cannot write the " + what);
  spdlog::info("wrote {}", path);
}

/// The SPEC section 6 table: each target pair measured as the pipeline measures a flight pair.
int runDistanceTable(const CalibrateArgs& a, const runtime::Settings& settings) {
  std::vector<calib::TargetPair> pairs;
  try {
    pairs = calib::parsePairsCsv(runtime::readTextFile(a.pairs, "pairs file"), a.pairs);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(e.what());
  }
  const std::filesystem::path base = std::filesystem::path(a.pairs).parent_path();
  auto resolve = [&](const std::string& p) {
    return std::filesystem::path(p).is_absolute() ? p : (base / p).string();
  };
  ui::CvGui& images = ui::cvGui("reading the target images");
  std::vector<altitude::CalibrationRow> rows;
  cv::Mat first, second;
  for (const calib::TargetPair& p : pairs) {
    const std::string where = a.pairs + ":" + std::to_string(p.line);
    for (const auto& [path, grid] : {std::pair{resolve(p.first), &first}, std::pair{resolve(p.second), &second}}) {
      const cv::Mat image = images.readColourImage(path);
      if (image.empty()) throw std::runtime_error(where + ": " + path + ": cannot read image");
      vision::extractField(image, settings.motion.field, *grid);
    }
    const calib::PairMeasurement m =
        calib::measurePair(first, second, p.baseline_m, settings.motion, settings.altitude.disparity,
                           settings.down.focal_length_px, settings.down.principal_point_px);
    if (!m.valid) {
      spdlog::warn("{}: pair left out: {}", where, m.why);
      continue;
    }
    spdlog::info("calibrate: {}: baseline {} m, actual {} m: disparity {} px, detected {} m", where,
                 number(p.baseline_m), number(p.actual_m), number(m.disparity_px, "%.3f"),
                 number(m.detected_m, "%.3f"));
    rows.push_back({p.baseline_m, m.detected_m, p.actual_m});
  }
  altitude::CalibrationTable table;
  try {
    table = altitude::CalibrationTable(rows);
  } catch (const std::invalid_argument& e) {
    throw calib::CalibrationError(a.pairs + ": " + std::to_string(rows.size()) + " of " +
                                  std::to_string(pairs.size()) + " pairs measured: " + e.what());
  }
  spdlog::info("calibrate: {} of {} pairs in the table", rows.size(), pairs.size());
  writeResult(a.out, table.toCsv(), "calibration table");
  return kExitOk;
}

int runCalibrate(const CalibrateArgs& a) {
  calib::Board board;
  runtime::Settings settings;
  if (a.video.empty() == a.pairs.empty()) {
    spdlog::error("give --video (with --board) or --pairs (see 'monoalt calibrate --help')");
    return kExitUsage;
  }
  if (!a.video.empty() && a.board.empty()) {
    spdlog::error("--video needs --board chessboard:COLSxROWS:SQUARE_M or charuco:... (see 'monoalt calibrate --help')");
    return kExitUsage;
  }
  try {
    if (!a.video.empty()) board = calib::parseBoard(a.board);
    runtime::SettingsLoader loader;
    if (!a.config.empty()) loader.addFile(a.config);
    settings = loader.load();
    for (const auto& w : loader.warnings()) spdlog::warn("{}", w);
  } catch (const std::invalid_argument& e) {
    spdlog::error("--board: {}", e.what());
    return kExitUsage;
  } catch (const runtime::ConfigError& e) {
    spdlog::error("{}", e.what());
    return kExitUsage;
  }
  if (!a.pairs.empty()) return runDistanceTable(a, settings);
  const runtime::CameraSettings& cam = a.camera == "forward" ? settings.forward : settings.down;
  const vision::FieldParams field{cam.interlaced, cam.field};
  capture::VideoReadOptions read;
  read.luma = true;
  capture::VideoFileSource source(a.video, "", read);
  calib::ViewCollector collector(board, a.views, vision::rowScale(field), vision::rowOffset(field));
  core::Frame frame;
  cv::Mat grid;
  int frames = 0, examined = 0;
  while (source.next(frame)) {
    ++frames;
    if ((frame.index % a.every) != 0) continue;
    ++examined;
    vision::extractField(frame.image, field, grid);
    collector.add(grid, frame.index);
  }
  if (frames == 0) throw std::runtime_error(a.video + ": no frames in the video");
  const cv::Size size = collector.frameSize();
  if (size.width != cam.width || size.height != cam.height) {
    spdlog::warn("{}: frames are {}x{}, {}.width/height say {}x{}", a.video, size.width, size.height, a.camera,
                 cam.width, cam.height);
  }
  using calib::Verdict;
  const int used = collector.count(Verdict::used);
  std::ostringstream report;
  report << frames << " frames, " << examined << " examined (every " << a.every << "), " << used << " views accepted";
  report << "; rejected: " << collector.count(Verdict::no_board) << " no board, " << collector.count(Verdict::blurred)
         << " blurred, " << collector.count(Verdict::too_small) << " too small (< "
         << number(100.0 * a.views.min_coverage, "%.0f") << "% of the image), " << collector.count(Verdict::duplicate)
         << " duplicate";
  if (used < calib::kMinViews) {
    std::string hint;
    if (used == 0 && collector.count(Verdict::no_board) == examined) {
      hint = "; no " + std::to_string(board.cols) + "x" + std::to_string(board.rows) +
             (board.kind == calib::Board::Kind::chessboard
                  ? " chessboard found (COLSxROWS counts inner corners)"
                  : " ChArUco board of dictionary " + board.dictionary_name + " found (COLSxROWS counts squares)");
    }
    throw calib::CalibrationError(a.video + ": " + report.str() + hint + "; at least " +
                                  std::to_string(calib::kMinViews) + " views are needed");
  }
  const std::vector<calib::View> views = calib::spreadViews(collector.views(), a.views.max_views);
  if (views.size() < collector.views().size()) {
    report << "; " << views.size() << " of the accepted spread through the video are used";
  }
  const calib::CalibrationResult r = calib::calibrate(views, board, size, a.estimate_k3);
  if (!r.outlier_frames.empty()) {
    report << "; " << r.outlier_frames.size() << " dropped as outliers (frames";
    for (const int f : r.outlier_frames) report << " " << f;
    report << ")";
  }
  report << "\nRMS reprojection error " << number(r.rms_px, "%.3f") << " px over " << r.view_rms_px.size()
         << " views; per view (frame: px):";
  for (std::size_t i = 0; i < r.view_rms_px.size(); ++i) {
    report << " " << r.frame_index[i] << ": " << number(r.view_rms_px[i], "%.3f");
  }
  report << "\nfx " << number(r.fx_px, "%.3f") << ", fy " << number(r.fy_px, "%.3f") << ", cx "
         << number(r.cx_px, "%.3f") << ", cy " << number(r.cy_px, "%.3f") << " px; k1 " << number(r.dist[0]) << ", k2 "
         << number(r.dist[1]) << ", p1 " << number(r.dist[2]) << ", p2 " << number(r.dist[3]) << ", k3 "
         << number(r.dist[4]) << (a.estimate_k3 ? "" : " (fixed)");
  std::istringstream lines(report.str());
  for (std::string line; std::getline(lines, line);) spdlog::info("calibrate: {}", line);
  if (std::abs(r.fx_px - r.fy_px) > 0.01 * r.fx_px) {
    spdlog::warn("fx and fy differ by more than 1% (non-square pixels): the altitude uses their mean");
  }
  const std::string text = fragment(a, r, report.str(), field.interlaced, field.field);
  writeResult(a.out, text, "calibration");
  return kExitOk;
}

}  // namespace

void addCalibrate(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<CalibrateArgs>();
  CLI::App* sub = app.add_subcommand(
      "calibrate", "Camera matrix and lens distortion from a chessboard video, or the calibration table (SPEC "
                   "section 6) from image pairs of targets at known distances");
  CLI::Option* video =
      sub->add_option("--video", args->video, "Video of a chessboard moved through the view (any FFmpeg-readable file)");
  sub->add_option("--board", args->board,
                  "chessboard:COLSxROWS:SQUARE_M (inner corners, square side in m) or "
                  "charuco:COLSxROWS:SQUARE_M:MARKER_M[:DICT] (squares; DICT 4x4_50 (default), 5x5_100, 6x6_250...)");
  sub->add_option("--pairs", args->pairs,
                  "CSV first,second,baseline_m,actual_m: image pairs of a target actual_m away taken baseline_m "
                  "apart; writes the table baseline_m,detected_m,actual_m for down.calibration_table")
      ->excludes(video);
  sub->add_option("--out", args->out,
                  "File to write (default: stdout): the config fragment (pass it with --config), or with --pairs "
                  "the table CSV");
  sub->add_option("--camera", args->camera, "Whose keys the fragment sets")->capture_default_str()
      ->check(CLI::IsMember({"down", "forward"}));
  sub->add_option("--config", args->config,
                  "YAML config: the camera's interlaced and field keys (interlaced: corners found on one field); "
                  "with --pairs every downward key (focal length, lens, matcher, disparity model)");
  sub->add_option("--every", args->every, "Look for the board in every N-th frame")->capture_default_str()
      ->check(CLI::Range(1, 1000));
  sub->add_option("--max-views", args->views.max_views, "Views used at most, spread through the video")
      ->capture_default_str()->check(CLI::Range(calib::kMinViews, 500));
  sub->add_option("--min-coverage", args->views.min_coverage, "Least fraction of the image the board's corners span")
      ->capture_default_str()->check(CLI::Range(0.0, 1.0));
  sub->add_option("--max-edge-width", args->views.max_edge_width_px,
                  "Blur limit: largest edge rise distance of the board, pixels")
      ->capture_default_str()->check(CLI::Range(0.5, 50.0));
  sub->add_option("--min-move", args->views.min_move_px,
                  "A view whose corners moved less than this (mean, px) from an accepted one is a duplicate")
      ->capture_default_str()->check(CLI::Range(0.0, 1000.0));
  sub->add_flag("--k3", args->estimate_k3, "Estimate k3 too (default: fixed at 0)");
  sub->footer(kExitCodesHelp);
  sub->callback([args, &commands] { commands.run = [args] { return runCalibrate(*args); }; });
}

}  // namespace monoalt::cli
