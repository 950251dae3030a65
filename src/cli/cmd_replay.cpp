// `monoalt replay FLIGHT_DIR --out OUT_DIR`: deterministic re-run of a recorded flight.
#include <filesystem>
#include <iostream>
#include <memory>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/runtime/replay.hpp"
#include "monoalt/runtime/settings.hpp"

namespace monoalt::cli {
namespace {

struct ReplayArgs {
  std::string bundle, out, config, mode = "auto";
  std::vector<std::string> sets;
  bool no_plot = false;
  bool no_report = false;
  bool overlay = false;
  bool quiet = false;
};

int runReplayCommand(const ReplayArgs& a) {
  runtime::SettingsLoader loader;
  runtime::Settings settings;
  try {
    const std::string flight_yaml = a.bundle + "/flight.yaml";
    if (std::filesystem::exists(flight_yaml)) loader.addFile(flight_yaml);
    if (!a.config.empty()) loader.addFile(a.config);
    for (const auto& s : a.sets) loader.addOverride(s);
    settings = loader.load();
  } catch (const runtime::ConfigError& e) {
    spdlog::error("{}", e.what());
    return kExitUsage;
  }
  for (const auto& w : loader.warnings()) spdlog::warn("{}", w);
  runtime::ReplayOptions options;
  options.bundle.dir = a.bundle;
  options.out_dir = a.out;
  options.manual_mode = a.mode == "manual";
  options.plot = !a.no_plot;
  options.report = !a.no_report;
  options.overlay = a.overlay;
  if (!a.quiet) {
    options.progress = [](std::size_t done, std::size_t total) {
      spdlog::info("replay: frame {}/{}", done, total);
    };
  }
  const runtime::ReplaySummary summary = runtime::runReplay(settings, options);
  // The summary is the result (stdout); what went wrong on the way is on stderr.
  std::cout << runtime::formatSummary(summary) << std::flush;
  for (const auto& w : summary.warnings) spdlog::warn("{}", w);
  if (!summary.error.empty()) {
    spdlog::error("{}", summary.error);
    return kExitFailure;
  }
  return kExitOk;
}

}  // namespace

void addReplay(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<ReplayArgs>();
  CLI::App* sub = app.add_subcommand("replay", "Re-run a recorded or simulated flight bundle");
  sub->add_option("FLIGHT_DIR", args->bundle, "Flight bundle directory")->required();
  sub->add_option("--out", args->out, "Output directory (altitude.csv, skyline.csv, control.csv, altitude.png, report.html)")->required();
  sub->add_option("--config", args->config, "YAML config (over the bundle's flight.yaml)");
  sub->add_option("--set", args->sets, "KEY=VALUE override, e.g. --set down.focal_length_px=812")
      ->take_all()->allow_extra_args(false);
  sub->add_option("--mode", args->mode, "Control laws as in auto or manual")->capture_default_str()
      ->check(CLI::IsMember({"auto", "manual"}));
  sub->add_flag("--no-plot", args->no_plot, "Skip the PNG plot");
  sub->add_flag("--no-report", args->no_report,
                "Skip report.html (one self-contained page: summary, withheld pairs, plots, overlay stills)");
  sub->add_flag("--overlay", args->overlay, "Write overlay.mkv: both cameras with block vectors and skyline drawn");
  sub->add_flag("--quiet", args->quiet, "No progress lines (warnings and errors are still shown)");
  sub->footer(kExitCodesHelp);
  sub->callback([args, &commands] { commands.run = [args] { return runReplayCommand(*args); }; });
}

}  // namespace monoalt::cli
