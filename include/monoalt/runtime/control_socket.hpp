// The `monoalt ctl` link: a Unix-domain socket, one request line ("auto", "manual", "status")
// and one reply per connection.
#pragma once

#include <functional>
#include <memory>
#include <string>

namespace monoalt::runtime {

/// Expands "$XDG_RUNTIME_DIR" (or /tmp/monoalt-UID when unset) in a socket path from config.
std::string expandSocketPath(const std::string& path);

class ControlSocketServer {
public:
  /// The handler gets the request word and returns the reply text. Throws std::runtime_error
  /// naming the path if the socket cannot be created or another daemon is listening on it.
  ControlSocketServer(const std::string& path, std::function<std::string(const std::string&)> handler);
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
