// `monoalt import`: a flight bundle from ordinary recordings and their NMEA log.
#include <chrono>
#include <iostream>
#include <memory>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/core/time.hpp"
#include "monoalt/runtime/importer.hpp"
#include "monoalt/runtime/telemetry.hpp"

namespace monoalt::cli {
namespace {

struct ImportArgs {
  runtime::ImportOptions options;
  bool quiet = false;
};

void printStream(const char* name, const runtime::StreamImport& s) {
  const capture::FrameTimingStats& t = s.timing;
  std::cout << name << ": " << s.video << " (" << s.codec << ", " << s.width << "x" << s.height << ")\n"
            << "  frames     " << t.kept << " of " << t.pictures << " pictures; " << t.dropped << " dropped in "
            << t.gaps << " gaps, " << t.repeated << " repeated and " << t.out_of_order
            << " out of order left out, " << t.untimed << " without a time\n"
            << "  clock      "
            << (t.on_grid ? "on a regular frame grid, period " + runtime::formatValue(1e3 * t.grid_period_s, 4) +
                                " ms, timestamps within " + runtime::formatValue(1e3 * t.grid_residual_max_s, 3) +
                                " ms of it"
                          : std::string("irregular: the timestamps as they are"))
            << "\n"
            << "  times      " << core::isoUtc(s.first_utc_s) << " to " << core::isoUtc(s.last_utc_s) << " (start from "
            << s.start_from << ")\n"
            << "  fields     " << capture::videoFieldOrderName(s.used) << " (from " << s.field_order_from << "; motion says "
            << capture::videoFieldOrderName(s.detected.order) << ", ratio " << runtime::formatValue(s.detected.ratio, 2)
            << " over " << s.detected.pairs_used << " frames; the file says " << capture::videoFieldOrderName(s.declared)
            << ")\n";
}

int runImport(ImportArgs& a) {
  if (!a.quiet) {
    auto last = std::chrono::steady_clock::now();
    a.options.progress = [last](std::size_t pictures) mutable {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::seconds(2)) return;
      last = now;
      spdlog::info("import: {} pictures read", pictures);
    };
  }
  const runtime::ImportReport report = runtime::importRecording(a.options);
  std::cout << "bundle " << a.options.out_dir << "\n";
  printStream("down", report.down);
  if (report.has_forward) printStream("forward", report.forward);
  std::cout << "gps: " << report.gps_fixes << " fixes from " << a.options.nmea_log << "\n" << std::flush;
  return kExitOk;
}

}  // namespace

void addImport(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<ImportArgs>();
  runtime::ImportOptions& o = args->options;
  CLI::App* sub = app.add_subcommand(
      "import", "Make a flight bundle from ordinary recordings (any FFmpeg-readable video) and their NMEA log");
  sub->add_option("--down", o.down_video, "Downward camera recording (MJPEG AVI, MP4, MKV...)")->required();
  sub->add_option("--forward", o.forward_video, "Forward camera recording (optional)");
  sub->add_option("--nmea", o.nmea_log, "NMEA 0183 log recorded during the flight")->required();
  sub->add_option("--out", o.out_dir, "Bundle directory to write (new or empty)")->required();
  sub->add_option("--start-utc", o.start_utc,
                  "UTC of the downward video's first picture: 2026-12-24T09:47:36.2Z or seconds since 1970 "
                  "(default: the file's creation time, else the log's first dated fix)");
  sub->add_option("--config", o.config, "Config file of the cameras: becomes the bundle's flight.yaml");
  sub->add_flag("--quiet", args->quiet, "No progress lines (warnings and errors are still shown)");
  sub->footer(kExitCodesHelp);
  sub->callback([args, &commands] { commands.run = [args] { return runImport(*args); }; });
}

}  // namespace monoalt::cli
