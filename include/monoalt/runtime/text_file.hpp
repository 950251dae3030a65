// Reading a whole text file, for the loaders of runtime and cli (core and the pure modules take
// the text, never the path).
#pragma once

#include <string>

namespace monoalt::runtime {

/// The whole contents of the file at `path`. Throws std::runtime_error with the one line
/// "PATH: cannot read WHAT" (e.g. "flight/gps.nmea: cannot read NMEA log") if it cannot be opened
/// or is a directory.
std::string readTextFile(const std::string& path, const std::string& what);

}  // namespace monoalt::runtime
