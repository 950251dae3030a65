// Internals of the NMEA reader shared by its parts: sentence decoding, epochs, plausibility.
#pragma once

#include <cstdint>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/nmea.hpp"

namespace monoalt::gps::detail {

constexpr std::int64_t kUsPerS = 1'000'000;
constexpr double kInf = std::numeric_limits<double>::infinity();

template <typename... Args>
std::string formatted(const char* fmt, Args... args) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

enum class Verdict { ok, bad_checksum, missing_checksum, malformed, truncated };

enum class Kind { gga, rmc, vtg, zda, gll };

/// What one GGA, RMC, VTG, ZDA or GLL contributes to its epoch.
struct Sentence {
  Kind kind = Kind::gga;
  std::optional<std::int64_t> tod_us;
  std::optional<std::int64_t> day;  // RMC or ZDA date, days since 1970-01-01
  bool position = false;            // lat/lon trusted
  double lat_deg = core::kNaN;
  double lon_deg = core::kNaN;
  double alt_msl_m = core::kNaN;
  int quality = 0;
  int satellites = 0;
  double hdop = core::kNaN;
  bool velocity = false;  // speed (and maybe course) trusted
  double speed_mps = core::kNaN;
  double course_deg = core::kNaN;
  double speed_quantum_mps = kInf;  // the resolution the receiver printed the speed with
};

/// One line read as a sentence.
struct DecodedLine {
  Verdict verdict = Verdict::ok;  ///< not ok: the line is bad and `what` says why
  std::string what;
  bool known = false;  ///< GGA, RMC, VTG, ZDA or GLL (else a well-formed sentence of another type)
  Sentence sentence;   ///< when ok and known
};

/// Validates and decodes one line (no line ending, not empty, not a comment). `fields` is scratch
/// space, reused from line to line.
DecodedLine decodeLine(std::string_view line, std::vector<std::string_view>& fields);

}  // namespace monoalt::gps::detail
