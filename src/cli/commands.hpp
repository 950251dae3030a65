// Subcommand registration: each add* declares its options and sets the command to run.
#pragma once

#include <functional>

#include <CLI/CLI.hpp>

namespace monoalt::cli {

struct Commands {
  std::function<int()> run = [] { return 0; };
};

void addSimulate(CLI::App& app, Commands& commands);
void addReplay(CLI::App& app, Commands& commands);
void addRun(CLI::App& app, Commands& commands);
void addCtl(CLI::App& app, Commands& commands);
void addImport(CLI::App& app, Commands& commands);
void addCalibrate(CLI::App& app, Commands& commands);

}  // namespace monoalt::cli
