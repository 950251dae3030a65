// A child process for tests that need a second program running beside them (gpsfake, the daemon):
// started with fork/exec, output to a file, stopped by signal, never waited on without a timeout.
#pragma once

#include <string>
#include <vector>

namespace monoalt::test {

class ChildProcess {
public:
  /// Starts `argv` (argv[0] searched in PATH), stdout and stderr appended to `log_path`.
  ChildProcess(const std::vector<std::string>& argv, const std::string& log_path);
  ~ChildProcess();  ///< SIGKILL and reap if still running
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  [[nodiscard]] int pid() const { return pid_; }
  [[nodiscard]] bool running();
  void signal(int sig);  ///< to the child's process group (it and what it started)
  /// Waits up to timeout_s for the exit; the exit code, 128+signal, or -1 on timeout.
  int wait(double timeout_s);

private:
  int pid_ = -1;
  int status_ = -1;
  bool reaped_ = false;
};

/// True if `program` is found in PATH.
bool haveProgram(const std::string& program);
/// A TCP port on 127.0.0.1 that was free a moment ago.
int freeLoopbackPort();

}  // namespace monoalt::test
