// `monoalt ctl [--socket PATH] auto|manual|status`: talks to a running daemon.
#include <iostream>
#include <memory>

#include <spdlog/spdlog.h>

#include "cli/commands.hpp"
#include "cli/console_log.hpp"
#include "monoalt/runtime/control_socket.hpp"
#include "monoalt/runtime/settings.hpp"

namespace monoalt::cli {
namespace {

struct CtlArgs {
  std::string request, socket;
};

int runCtl(const CtlArgs& a) {
  const std::string path = runtime::expandSocketPath(a.socket.empty() ? runtime::Settings{}.live.socket : a.socket);
  std::string reply;
  try {
    reply = runtime::controlRequest(path, a.request);
  } catch (const std::exception& e) {
    spdlog::error("ctl: {}", e.what());
    return kExitFailure;
  }
  std::cout << reply;
  if (reply.rfind("REFUSED", 0) == 0 || reply.rfind("ERROR", 0) == 0) return kExitFailure;
  return kExitOk;
}

}  // namespace

void addCtl(CLI::App& app, Commands& commands) {
  auto args = std::make_shared<CtlArgs>();
  CLI::App* sub = app.add_subcommand("ctl", "Switch a running daemon to AUTO or MANUAL, or print its status");
  sub->add_option("REQUEST", args->request, "auto, manual or status")->required()
      ->check(CLI::IsMember({"auto", "manual", "status"}));
  sub->add_option("--socket", args->socket, "Control socket (default: control.socket, $XDG_RUNTIME_DIR/monoalt.sock)");
  sub->footer(std::string(kExitCodesHelp) +
              "\nA request the daemon refuses (REFUSED), or no daemon answering, exits 1.");
  sub->callback([args, &commands] { commands.run = [args] { return runCtl(*args); }; });
}

}  // namespace monoalt::cli
