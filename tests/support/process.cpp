// Subprocess helper for integration tests.
#include "support/process.hpp"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <cstdlib>
#include <sys/wait.h>
#include <unistd.h>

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
  // stderr to a file of its own, stdout through the pipe: the two streams stay apart.
  char err_path[] = "/tmp/monoalt-test-stderr-XXXXXX";
  const int err_fd = mkstemp(err_path);
  if (err_fd < 0) return r;
  close(err_fd);
  // The command in braces: a redirection inside it (its own 2>&1) still applies.
  const std::string cmd = "{ " + command + " ; } 2>'" + err_path + "'";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (pipe != nullptr) {
    std::array<char, 4096> buf{};
    std::size_t n = 0;
    while ((n = std::fread(buf.data(), 1, buf.size(), pipe)) > 0) r.out.append(buf.data(), n);
    const int status = pclose(pipe);
    r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::ifstream in(err_path, std::ios::binary);
  r.err.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  unlink(err_path);
  r.output = r.out + r.err;
  return r;
}

}  // namespace monoalt::test
