// Runs the monoalt executable from tests, capturing its exit code and output.
#pragma once

#include <string>

namespace monoalt::test {

struct CommandResult {
  int exit_code = -1;  ///< -1: could not be run; 128+N: killed by signal N (134: abort)
  std::string output;  ///< stdout then stderr
  std::string out;     ///< stdout alone (results)
  std::string err;     ///< stderr alone (errors, warnings, progress)
};

/// Path of the built monoalt executable.
std::string monoaltBinary();
/// A fresh, empty scratch directory under the build tree for one test.
std::string scratchDir(const std::string& name);
/// Runs `monoalt <args>` through the shell; args must be shell-quoted by the caller.
CommandResult runMonoalt(const std::string& args);
/// Runs a shell command line (quoted by the caller), its stdout and stderr captured apart.
CommandResult runCommand(const std::string& command);

}  // namespace monoalt::test
