// Parsing of a `monoalt ctl` request line (control_request.hpp): no I/O, no state.
#include "monoalt/runtime/control_request.hpp"

namespace monoalt::runtime {

const char* controlWord(ControlCommand command) {
  switch (command) {
    case ControlCommand::automatic: return "auto";
    case ControlCommand::manual: return "manual";
    case ControlCommand::status: return "status";
  }
  return "?";
}

ControlRequest parseControlRequest(std::string_view line) {
  constexpr std::string_view blanks = " \t\r";
  const auto first = line.find_first_not_of(blanks);
  std::string_view word;
  if (first != std::string_view::npos) word = line.substr(first, line.find_last_not_of(blanks) - first + 1);
  for (const ControlCommand c : {ControlCommand::automatic, ControlCommand::manual, ControlCommand::status}) {
    if (word == controlWord(c)) return {c, {}};
  }
  if (word.empty()) return {std::nullopt, "empty request (auto, manual, status)"};
  constexpr std::size_t kQuoted = 40;
  std::string quoted;
  for (const char ch : word.substr(0, kQuoted)) quoted += ch >= 0x20 && ch < 0x7f ? ch : '?';
  if (word.size() > kQuoted) quoted += "...";
  return {std::nullopt, "unknown request '" + quoted + "' (auto, manual, status)"};
}

std::optional<std::size_t> requestLineLength(std::string_view received) {
  const auto nl = received.find('\n');
  if (nl == std::string_view::npos) return std::nullopt;
  return nl;
}

}  // namespace monoalt::runtime
