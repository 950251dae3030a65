// The display check of display.hpp: the environment, a connection to the X server or the Wayland
// compositor, then a window opened and closed in a child process.
#include "monoalt/ui/display.hpp"

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <cstring>

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include "monoalt/ui/cv_gui.hpp"

namespace monoalt::ui {
namespace {

std::string env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr ? v : "";
}

/// Connects to a Unix socket (abstract when `abstract`); empty on success, else why not.
std::string connectUnix(const std::string& path, bool abstract) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  const std::size_t offset = abstract ? 1 : 0;
  if (path.size() + offset >= sizeof addr.sun_path) return path + ": path too long";
  std::memcpy(addr.sun_path + offset, path.data(), path.size());
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return std::strerror(errno);
  const auto len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + offset + path.size() + (abstract ? 0 : 1));
  const bool ok = connect(fd, reinterpret_cast<const sockaddr*>(&addr), len) == 0;
  const std::string why = ok ? "" : std::strerror(errno);
  close(fd);
  return why;
}

std::string connectTcp(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &found) != 0 || found == nullptr) {
    return "cannot resolve host '" + host + "'";
  }
  std::string why = "no address";
  for (const addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    const bool ok = connect(fd, a->ai_addr, a->ai_addrlen) == 0;
    why = ok ? "" : std::strerror(errno);
    close(fd);
    if (ok) break;
  }
  freeaddrinfo(found);
  return why;
}

/// Whether the X server of DISPLAY ("[host]:N[.S]", host empty or "unix": the local socket) takes
/// a connection; empty when it does. What it says after that is for the child's try to find out.
std::string xServerProblem(const std::string& display) {
  const auto colon = display.rfind(':');
  if (colon == std::string::npos) return "DISPLAY=" + display + ": not of the form [host]:N";
  const std::string host = display.substr(0, colon);
  const std::string rest = display.substr(colon + 1);
  const std::string number = rest.substr(0, rest.find('.'));
  if (number.empty() || number.find_first_not_of("0123456789") != std::string::npos) {
    return "DISPLAY=" + display + ": not of the form [host]:N";
  }
  if (host.empty() || host == "unix") {
    const std::string path = "/tmp/.X11-unix/X" + number;
    if (connectUnix(path, true).empty()) return "";  // Linux servers listen on the abstract name too
    const std::string why = connectUnix(path, false);
    return why.empty() ? "" : "DISPLAY=" + display + ": no X server (" + path + ": " + why + ")";
  }
  if (host.find('/') != std::string::npos) return "";  // a launchd-style path: leave it to the try
  const std::string why = connectTcp(host, 6000 + std::stoi(number));
  return why.empty() ? "" : "DISPLAY=" + display + ": no X server (" + why + ")";
}

std::string waylandProblem(const std::string& name) {
  const std::string dir = env("XDG_RUNTIME_DIR");
  if (name[0] != '/' && dir.empty()) return "WAYLAND_DISPLAY=" + name + ": XDG_RUNTIME_DIR is not set";
  const std::string path = name[0] == '/' ? name : dir + "/" + name;
  const std::string why = connectUnix(path, false);
  return why.empty() ? "" : "WAYLAND_DISPLAY=" + name + ": no compositor (" + path + ": " + why + ")";
}

/// The first line of `text` that says something.
std::string firstLine(const std::string& text) {
  std::size_t from = 0;
  while (from < text.size()) {
    const std::size_t end = std::min(text.find('\n', from), text.size());
    std::string line = text.substr(from, end - from);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) return line;
    from = end + 1;
  }
  return "";
}

/// Opens and closes a window in a child process; empty when it worked, else what the child said.
std::string tryWindow(double timeout_s) {
  int out[2];
  if (pipe2(out, O_CLOEXEC) != 0) return std::string("cannot check the display: ") + std::strerror(errno);
  const pid_t pid = fork();
  if (pid < 0) {
    close(out[0]);
    close(out[1]);
    return std::string("cannot check the display: ") + std::strerror(errno);
  }
  if (pid == 0) {
    dup2(out[1], STDERR_FILENO);
    const int null = open("/dev/null", O_WRONLY);
    if (null >= 0) dup2(null, STDOUT_FILENO);
    try {
      CvGui& gui = cvGui("the operator window");
      gui.openWindow("monoalt display check");
      (void)gui.showInWindow("monoalt display check", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(0)), 1);
      gui.closeWindow("monoalt display check");
    } catch (const std::exception& e) {
      const std::string msg = std::string(e.what()) + "\n";
      (void)!write(STDERR_FILENO, msg.data(), msg.size());
      _exit(3);
    }
    _exit(0);
  }
  close(out[1]);
  std::string said;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  bool timed_out = false;
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{out[0], POLLIN, 0};
    const int r = poll(&p, 1, static_cast<int>(left.count()));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) continue;
    char buf[1024];
    const ssize_t n = read(out[0], buf, sizeof buf);
    if (n <= 0) break;  // the child is done (its stderr closed at exit)
    if (said.size() < 8192) said.append(buf, static_cast<std::size_t>(n));
  }
  close(out[0]);
  if (timed_out) kill(pid, SIGKILL);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) return "opening a window did not finish within " + std::to_string(static_cast<int>(timeout_s)) + " s";
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return "";
  std::string why = firstLine(said);
  if (why.empty()) {
    why = WIFSIGNALED(status) ? std::string("killed by ") + strsignal(WTERMSIG(status))
                              : "exit " + std::to_string(WEXITSTATUS(status));
  }
  return "cannot open a window: " + why;
}

}  // namespace

std::string displayProblem(double timeout_s) {
  if (env("QT_QPA_PLATFORM").empty()) {
    const std::string x = env("DISPLAY"), wayland = env("WAYLAND_DISPLAY");
    if (x.empty() && wayland.empty()) return "no display (DISPLAY and WAYLAND_DISPLAY are not set)";
    const std::string x_problem = x.empty() ? "" : xServerProblem(x);
    const std::string w_problem = wayland.empty() ? "" : waylandProblem(wayland);
    const bool x_ok = !x.empty() && x_problem.empty(), w_ok = !wayland.empty() && w_problem.empty();
    if (!x_ok && !w_ok) {
      if (x_problem.empty()) return w_problem;
      return w_problem.empty() ? x_problem : x_problem + "; " + w_problem;
    }
  }
  return tryWindow(timeout_s);
}

}  // namespace monoalt::ui
