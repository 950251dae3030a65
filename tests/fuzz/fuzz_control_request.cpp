// Fuzz target: the control socket's request parsing (runtime::requestLineLength, then
// parseControlRequest on each line), as the socket loop applies them to the bytes received.
// Never throws; an error is one line of printable ASCII and at most a bounded length.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "monoalt/runtime/control_request.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view received(reinterpret_cast<const char*>(data), size);
  while (true) {
    const auto length = monoalt::runtime::requestLineLength(received);
    const std::string_view line = length ? received.substr(0, *length) : received;
    if (length && (*length >= received.size() || received[*length] != '\n')) std::abort();
    const auto request = monoalt::runtime::parseControlRequest(line);
    if (request.command.has_value() == !request.error.empty()) std::abort();  // exactly one of them
    if (request.error.size() > 120) std::abort();
    for (const char c : request.error) {
      if (c < 0x20 || c >= 0x7f) std::abort();
    }
    if (!length) break;
    received.remove_prefix(*length + 1);
  }
  return 0;
}
