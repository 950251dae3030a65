// The `monoalt ctl` link: a Unix-domain socket, one request line ("auto", "manual", "status")
// and one reply per connection; many clients at once, none able to delay another.
#pragma once

#include <cstddef>
#include <functional>
#include <memory>
#include <string>

#include "monoalt/runtime/control_request.hpp"

namespace monoalt::runtime {

/// Expands "$XDG_RUNTIME_DIR" (or /tmp/monoalt-UID when unset) in a socket path from config.
std::string expandSocketPath(const std::string& path);

/// What one client may take of the server.
struct ControlSocketLimits {
  std::size_t max_request_bytes = 256;  ///< a longer line is answered with an ERROR and closed
  double idle_timeout_s = 5.0;          ///< a client that sends or reads nothing for this long is closed
  std::size_t max_clients = 64;         ///< one more closes the client idle the longest
};

class ControlSocketServer {
public:
  /// The handler gets each parsed request and returns the reply text; a line that is not a
  /// request is answered "ERROR: ..." without it. The socket file gets mode 0660 (and group
  /// `monoalt` where that group exists); a stale one (nobody listening) is replaced. Throws
  /// std::runtime_error naming the path if the socket cannot be created or another daemon is
  /// listening on it.
  ControlSocketServer(const std::string& path, std::function<std::string(ControlCommand)> handler,
                      ControlSocketLimits limits = {});
  ~ControlSocketServer();  ///< stops, removes the socket file
  ControlSocketServer(const ControlSocketServer&) = delete;
  ControlSocketServer& operator=(const ControlSocketServer&) = delete;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Sends one request and returns the reply. Throws std::runtime_error naming the path if no
/// daemon answers within `timeout_s`.
std::string controlRequest(const std::string& path, const std::string& request, double timeout_s = 3.0);

}  // namespace monoalt::runtime
