// One format for every message monoalt writes on stderr: "monoalt: error: ...",
// "monoalt: warning: ...", progress as "monoalt: ..."; results alone go to stdout.
#pragma once

#include <string>

namespace monoalt::cli {

/// Exit codes, the same for every command (and in every --help).
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  ///< a runtime failure: a device, a file part-way, a fatal fault
inline constexpr int kExitUsage = 2;    ///< bad usage or configuration: an option, a key, a value, a config file
inline constexpr const char* kExitCodesHelp =
    "Exit codes: 0 ok; 1 runtime failure; 2 bad usage or configuration (an unknown option,\n"
    "an unknown --set key, a bad value, an unreadable config file). Errors and warnings go to\n"
    "stderr as 'monoalt: error: ...' and 'monoalt: warning: ...', results to stdout.";

/// The default logger: stderr, "monoalt: <level word>message" (no word for info, which is progress).
void useConsoleLog();

/// The daemon's logger: the same lines with a timestamp in front, on stderr and, when `file` is
/// not empty, in a rotating file.
void useDaemonLog(const std::string& file);

/// `text` on one line: newlines become "; " (a library's message may span lines).
std::string oneLine(const std::string& text);

}  // namespace monoalt::cli
