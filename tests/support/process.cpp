// Subprocess helper for integration tests.
#include "support/process.hpp"

#include <array>
#include <cstdio>
#include <filesystem>
#include <sys/wait.h>

namespace monoalt::test {

std::string monoaltBinary() { return std::string(MONOALT_BINARY_DIR) + "/monoalt"; }

std::string scratchDir(const std::string& name) {
  const auto dir = std::filesystem::path(MONOALT_BINARY_DIR) / "test-scratch" / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir.string();
}

CommandResult runMonoalt(const std::string& args) { return runCommand(monoaltBinary() + " " + args); }

CommandResult runCommand(const std::string& command) {
  CommandResult r;
  const std::string cmd = command + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe == nullptr) return r;
  std::array<char, 4096> buf{};
  while (std::fgets(buf.data(), static_cast<int>(buf.size()), pipe) != nullptr) r.output += buf.data();
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

}  // namespace monoalt::test
