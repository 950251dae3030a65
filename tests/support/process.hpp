// Runs the monoalt executable from tests, capturing its exit code and output.
#pragma once

#include <string>

namespace monoalt::test {

struct CommandResult {
  int exit_code = -1;
  std::string output;  ///< stdout and stderr, interleaved
};

/// Path of the built monoalt executable.
std::string monoaltBinary();
/// A fresh, empty scratch directory under the build tree for one test.
std::string scratchDir(const std::string& name);
/// Runs `monoalt <args>` through the shell; args must be shell-quoted by the caller.
CommandResult runMonoalt(const std::string& args);
/// Runs a shell command line (quoted by the caller), stderr with stdout.
CommandResult runCommand(const std::string& command);

}  // namespace monoalt::test
