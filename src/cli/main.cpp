// monoalt: one executable, one subcommand per job (simulate, replay, run, ctl, import, calibrate).
#include <csignal>

#include <CLI/CLI.hpp>
#include <opencv2/core/utility.hpp>
#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/runtime/settings.hpp"

int main(int argc, char** argv) {
  using namespace monoalt::cli;
  useConsoleLog();
  // The pipeline is one thread per stream by design; OpenCV's own worker pool would only add
  // scheduling noise (and latency) to each stage.
  cv::setNumThreads(1);
  // A write past a file-size limit (ulimit -f, systemd LimitFSIZE) is then an error its writer
  // reports (EFBIG: the recording stops with its alarm), not a silent death by SIGXFSZ.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"monoalt: vision-based terrain hold for small fixed-wing UAVs (ground-station daemon)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "monoalt 0.1.0");
  app.footer(kExitCodesHelp);
  Commands commands;
  addSimulate(app, commands);
  addReplay(app, commands);
  addRun(app, commands);
  addCtl(app, commands);
  addImport(app, commands);
  addCalibrate(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version: on stdout, exit 0
    std::string help = "monoalt";
    for (const CLI::App* sub : app.get_subcommands()) help += " " + sub->get_name();
    if (help == "monoalt" && argc > 1 && argv[1][0] != '-') {
      spdlog::error("unknown command '{}' (simulate, replay, run, ctl, import, calibrate; see 'monoalt --help')", argv[1]);
    } else {
      spdlog::error("{} (see '{} --help')", oneLine(e.what()), help);
    }
    return kExitUsage;
  }
  try {
    return commands.run();
  } catch (const monoalt::runtime::ConfigError& e) {  // found after the start, e.g. a calibration table
    spdlog::error("{}", oneLine(e.what()));
    return kExitUsage;
  } catch (const std::exception& e) {
    spdlog::error("{}", oneLine(e.what()));
    return kExitFailure;
  }
}
