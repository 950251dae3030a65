// The `monoalt ctl` request language: one line, "auto", "manual" or "status". A pure function of
// the bytes received, so that it can be tested and fuzzed without a socket.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace monoalt::runtime {

enum class ControlCommand { automatic, manual, status };

/// The request word of a command ("auto", "manual", "status").
const char* controlWord(ControlCommand command);

struct ControlRequest {
  std::optional<ControlCommand> command;  ///< empty: not a request, see `error`
  std::string error;                      ///< why not, one line of printable ASCII (for the ERROR reply)
};

/// Parses one request line, without its newline: the word, with blanks (space, tab, CR) around
/// it ignored. Anything else is an error that quotes at most 40 bytes of the line, bytes that
/// are not printable ASCII shown as '?'.
ControlRequest parseControlRequest(std::string_view line);

/// A request ends at the first '\n'. The length of the line in `received` (without its '\n'),
/// or nothing while no newline has come.
std::optional<std::size_t> requestLineLength(std::string_view received);

}  // namespace monoalt::runtime
