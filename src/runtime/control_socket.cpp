// Unix-domain control socket: server thread with a poll loop, and the one-shot client.
#include "monoalt/runtime/control_socket.hpp"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <thread>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

namespace monoalt::runtime {
namespace {

sockaddr_un socketAddress(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof addr.sun_path) throw std::runtime_error(path + ": socket path too long");
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

bool waitFd(int fd, short events, int timeout_ms) {
  pollfd p{fd, events, 0};
  int r = 0;
  do {
    r = poll(&p, 1, timeout_ms);
  } while (r < 0 && errno == EINTR);
  return r > 0;
}

/// Reads up to a newline or EOF, at most 4 KiB, within the timeout.
std::string readLine(int fd, int timeout_ms, bool whole) {
  std::string out;
  char buf[512];
  while (out.size() < 65536 && waitFd(fd, POLLIN, timeout_ms)) {
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
    if (!whole && out.find('\n') != std::string::npos) break;
  }
  return out;
}

}  // namespace

std::string expandSocketPath(const std::string& path) {
  const std::string var = "$XDG_RUNTIME_DIR";
  const auto at = path.find(var);
  if (at == std::string::npos) return path;
  const char* xdg = std::getenv("XDG_RUNTIME_DIR");
  const std::string base = xdg != nullptr && *xdg != '\0' ? xdg : "/tmp";
  std::string name = path.substr(at + var.size());
  if (xdg == nullptr || *xdg == '\0') name = "/monoalt-" + std::to_string(getuid()) + ".sock";
  return path.substr(0, at) + base + name;
}

struct ControlSocketServer::Impl {
  std::string path;
  int fd = -1;
  std::function<std::string(const std::string&)> handler;
  std::jthread worker;

  void run(const std::stop_token& stop) {
    while (!stop.stop_requested()) {
      if (!waitFd(fd, POLLIN, 100)) continue;
      const int client = accept(fd, nullptr, nullptr);
      if (client < 0) continue;
      std::string request = readLine(client, 1000, false);
      while (!request.empty() && (request.back() == '\n' || request.back() == '\r' || request.back() == ' ')) {
        request.pop_back();
      }
      std::string reply;
      try {
        reply = handler(request);
      } catch (const std::exception& e) {
        reply = std::string("ERROR: ") + e.what() + "\n";
      }
      const char* p = reply.data();
      std::size_t left = reply.size();
      while (left > 0 && waitFd(client, POLLOUT, 1000)) {
        const ssize_t n = send(client, p, left, MSG_NOSIGNAL);
        if (n <= 0) break;
        p += n;
        left -= static_cast<std::size_t>(n);
      }
      close(client);
    }
  }
};

ControlSocketServer::ControlSocketServer(const std::string& path, std::function<std::string(const std::string&)> handler)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->handler = std::move(handler);
  const sockaddr_un addr = socketAddress(path);
  // A socket file left by a daemon that died is removed; one that answers belongs to a live daemon.
  if (access(path.c_str(), F_OK) == 0) {
    const int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool alive = connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    close(probe);
    if (alive) throw std::runtime_error(path + ": another monoalt daemon is listening on this control socket");
    unlink(path.c_str());
  }
  impl_->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (impl_->fd < 0 || bind(impl_->fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 ||
      listen(impl_->fd, 8) != 0) {
    const std::string why = std::strerror(errno);
    if (impl_->fd >= 0) close(impl_->fd);
    throw std::runtime_error(path + ": cannot create the control socket (control.socket): " + why);
  }
  impl_->worker = std::jthread([this](std::stop_token stop) { impl_->run(stop); });
}

ControlSocketServer::~ControlSocketServer() {
  impl_->worker.request_stop();
  if (impl_->worker.joinable()) impl_->worker.join();
  close(impl_->fd);
  unlink(impl_->path.c_str());
}

std::string controlRequest(const std::string& path, const std::string& request, double timeout_s) {
  const sockaddr_un addr = socketAddress(path);
  const int fd = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0 || connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    const std::string why = std::strerror(errno);
    if (fd >= 0) close(fd);
    throw std::runtime_error(path + ": no monoalt daemon answers on this socket (" + why + ")");
  }
  const std::string line = request + "\n";
  if (send(fd, line.data(), line.size(), MSG_NOSIGNAL) != static_cast<ssize_t>(line.size())) {
    close(fd);
    throw std::runtime_error(path + ": cannot send the request");
  }
  shutdown(fd, SHUT_WR);
  const std::string reply = readLine(fd, static_cast<int>(timeout_s * 1000.0), true);
  close(fd);
  if (reply.empty()) throw std::runtime_error(path + ": the daemon gave no reply within " + std::to_string(timeout_s) + " s");
  return reply;
}

}  // namespace monoalt::runtime
