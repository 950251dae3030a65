// monoalt: one executable, one subcommand per job (simulate, replay, run, ctl).
#include <CLI/CLI.hpp>
#include <opencv2/core/utility.hpp>
#include <spdlog/spdlog.h>

#include "cli/commands.hpp"

int main(int argc, char** argv) {
  // The pipeline is one thread per stream by design; OpenCV's own worker pool would only add
  // scheduling noise (and latency) to each stage.
  cv::setNumThreads(1);
  CLI::App app{"monoalt: vision-based terrain hold for small fixed-wing UAVs (ground-station daemon)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "monoalt 0.1.0");
  monoalt::cli::Commands commands;
  monoalt::cli::addSimulate(app, commands);
  monoalt::cli::addReplay(app, commands);
  monoalt::cli::addRun(app, commands);
  monoalt::cli::addCtl(app, commands);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return commands.run();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
