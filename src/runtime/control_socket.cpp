// Unix-domain control socket: one server thread polling every client, and the one-shot client.
#include "monoalt/runtime/control_socket.hpp"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string_view>
#include <thread>
#include <vector>

#include <grp.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

namespace monoalt::runtime {
namespace {

sockaddr_un socketAddress(const std::string& path) {
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  if (path.size() >= sizeof addr.sun_path) throw std::runtime_error(path + ": socket path too long");
  std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
  return addr;
}

/// The client's read of the reply: everything up to the server's close, within `timeout_ms` in all.
std::string readReply(int fd, int timeout_ms) {
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  char buf[512];
  while (out.size() < 65536) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count();
    if (left <= 0) break;
    pollfd p{fd, POLLIN, 0};
    const int r = poll(&p, 1, static_cast<int>(left));
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;
    const ssize_t n = read(fd, buf, sizeof buf);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

/// The group `monoalt`, where it exists, may use the socket (mode 0660): operators need not be
/// the daemon's user. False (with why) when the group exists but cannot be given the socket.
bool setGroup(const std::string& path, std::string& why) {
  std::vector<char> buf(16384);
  group entry{};
  group* found = nullptr;
  if (getgrnam_r("monoalt", &entry, buf.data(), buf.size(), &found) != 0 || found == nullptr) return true;
  if (chown(path.c_str(), static_cast<uid_t>(-1), found->gr_gid) == 0) return true;
  why = std::string("cannot give the control socket to group monoalt: ") + std::strerror(errno) +
        " (is the daemon's user in it?); only its own user can use it";
  return false;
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

/// One connected client: the bytes of its request so far, then the reply still to send.
struct Client {
  int fd = -1;
  std::string in, out;
  bool replied = false;  ///< the reply is in `out`: nothing more is read
  std::chrono::steady_clock::time_point idle_since;
};

struct ControlSocketServer::Impl {
  using Clock = std::chrono::steady_clock;
  std::string path;
  int fd = -1;
  std::function<std::string(ControlCommand)> handler;
  ControlSocketLimits limits;
  std::vector<Client> clients;
  std::jthread worker;

  std::string answer(std::string_view line) const {
    const ControlRequest r = parseControlRequest(line);
    if (!r.command) return "ERROR: " + r.error + "\n";
    try {
      return handler(*r.command);
    } catch (const std::exception& e) {
      return std::string("ERROR: ") + e.what() + "\n";
    }
  }

  /// Takes every pending connection. Past max_clients, the client idle the longest (one that
  /// stalls: a ctl sends its request as it connects) is closed to make room, so that clients that
  /// connect and say nothing can never keep `monoalt ctl manual` out.
  void acceptAll() {
    for (;;) {
      const int c = accept4(fd, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (c < 0) return;  // EAGAIN: none left (or an error the next poll will show again)
      if (!clients.empty() && clients.size() >= limits.max_clients) {
        const auto oldest = std::min_element(clients.begin(), clients.end(), [](const Client& a, const Client& b) {
          return a.idle_since < b.idle_since;
        });
        close(oldest->fd);
        clients.erase(oldest);
      }
      clients.push_back({c, {}, {}, false, Clock::now()});
    }
  }

  /// Reads what the client sent; false when it is to be closed (EOF before a request, an error).
  bool readFrom(Client& c) {
    char buf[512];
    for (;;) {
      const ssize_t n = read(c.fd, buf, sizeof buf);
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      if (n == 0) {  // the client's end of the request (ctl shuts down its writing side)
        if (c.in.empty()) return false;
        c.out = answer(c.in);
        c.replied = true;
        return true;
      }
      c.idle_since = Clock::now();
      c.in.append(buf, static_cast<std::size_t>(n));
      if (const auto len = requestLineLength(c.in); len && *len <= limits.max_request_bytes) {
        c.out = answer(std::string_view(c.in).substr(0, *len));
        c.replied = true;
        return true;
      }
      if (c.in.size() > limits.max_request_bytes) {
        c.out = "ERROR: request longer than " + std::to_string(limits.max_request_bytes) + " bytes\n";
        c.replied = true;
        return true;
      }
    }
  }

  /// Sends what the socket takes now; false when done (all sent, or the client went away).
  static bool writeTo(Client& c) {
    while (!c.out.empty()) {
      const ssize_t n = send(c.fd, c.out.data(), c.out.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
      c.out.erase(0, static_cast<std::size_t>(n));
      c.idle_since = Clock::now();
    }
    return false;
  }

  // One thread, every socket non-blocking, one poll over all: a client that stalls (sends half a
  // line, or nothing, or never reads its reply) only ever costs its own slot until its idle timeout.
  void run(const std::stop_token& stop) {
    const auto idle = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(limits.idle_timeout_s));
    std::vector<pollfd> fds;
    while (!stop.stop_requested()) {
      fds.assign(1, pollfd{fd, POLLIN, 0});
      auto wake = Clock::now() + std::chrono::milliseconds(100);  // to see stop requests
      for (const Client& c : clients) {
        fds.push_back({c.fd, static_cast<short>(c.replied ? POLLOUT : POLLIN), 0});
        wake = std::min(wake, c.idle_since + idle);
      }
      const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(wake - Clock::now()).count();
      const int timeout_ms = static_cast<int>(std::clamp<long long>(wait + 1, 0, 100));
      if (poll(fds.data(), fds.size(), timeout_ms) < 0 && errno != EINTR) continue;
      const auto now = Clock::now();
      std::size_t kept = 0;
      for (std::size_t i = 0; i < clients.size(); ++i) {
        Client& c = clients[i];
        const short ev = fds[i + 1].revents;
        bool open = true;
        if (ev != 0) {
          if (!c.replied) open = (ev & (POLLIN | POLLHUP | POLLERR)) != 0 ? readFrom(c) : true;
          // A reply is sent at once where the socket takes it (nearly always: it is short).
          if (open && c.replied) open = writeTo(c);
        }
        if (open && now - c.idle_since >= idle) open = false;
        if (open) {
          if (kept != i) clients[kept] = std::move(c);  // never a self-move: it would empty the strings
          ++kept;
        } else {
          close(c.fd);
        }
      }
      clients.resize(kept);
      if ((fds[0].revents & POLLIN) != 0) acceptAll();
    }
    for (const Client& c : clients) close(c.fd);
    clients.clear();
  }
};

ControlSocketServer::ControlSocketServer(const std::string& path, std::function<std::string(ControlCommand)> handler,
                                         ControlSocketLimits limits)
    : impl_(std::make_unique<Impl>()) {
  impl_->path = path;
  impl_->handler = std::move(handler);
  impl_->limits = limits;
  const sockaddr_un addr = socketAddress(path);
  // A socket file left by a daemon that died is removed; one that answers belongs to a live daemon.
  if (access(path.c_str(), F_OK) == 0) {
    const int probe = socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const bool alive = connect(probe, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;
    close(probe);
    if (alive) throw std::runtime_error(path + ": another monoalt daemon is listening on this control socket");
    unlink(path.c_str());
  }
  impl_->fd = socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  // Mode and group are set between bind and listen: nobody can connect before they hold.
  const bool made = impl_->fd >= 0 && bind(impl_->fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0 &&
                    chmod(path.c_str(), 0660) == 0;
  if (made) {
    std::string why;
    if (!setGroup(path, why)) spdlog::warn("{}: {}", path, why);
  }
  if (!made || listen(impl_->fd, 64) != 0) {
    const std::string why = std::strerror(errno);
    if (impl_->fd >= 0) close(impl_->fd);
    unlink(path.c_str());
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
  const std::string reply = readReply(fd, static_cast<int>(timeout_s * 1000.0));
  close(fd);
  if (reply.empty()) {
    throw std::runtime_error(path + ": the daemon gave no reply within " + std::to_string(timeout_s) + " s");
  }
  return reply;
}

}  // namespace monoalt::runtime
