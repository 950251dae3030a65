// Strict NMEA 0183 reader: GGA, RMC and VTG from any talker, grouped into one GpsFix per epoch.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::gps {

/// What the reader saw. Every line lands in exactly one of the counters after `lines`.
struct NmeaStats {
  std::size_t lines = 0;          ///< non-empty lines read (comment lines starting with '#' excluded)
  std::size_t comments = 0;       ///< '#' lines (gpsd's test-log headers)
  std::size_t used = 0;           ///< GGA/RMC/VTG sentences decoded and used
  std::size_t other_sentences = 0;///< well-formed sentences of other types (GSA, GSV, ...), ignored
  std::size_t bad_checksum = 0;   ///< checksum present but wrong
  std::size_t missing_checksum = 0;
  std::size_t malformed = 0;      ///< no '$', bad characters, wrong field count, unparsable number
  std::size_t truncated = 0;      ///< line cut short (e.g. '*' with fewer than 2 hex digits)
  std::size_t time_backwards = 0; ///< epochs whose time went back; skipped
  [[nodiscard]] std::size_t rejected() const {
    return bad_checksum + missing_checksum + malformed + truncated + time_backwards;
  }
};

struct NmeaIssue {
  std::size_t line = 0;  ///< 1-based line number in the input
  std::string what;      ///< one line, e.g. "bad checksum (got 4F, computed 4E)"
};

struct NmeaLog {
  std::vector<core::GpsFix> fixes;  ///< one per epoch, strictly increasing utc_s
  std::vector<std::size_t> fix_lines;  ///< per fix, the 1-based line of its epoch's first GGA/RMC
  NmeaStats stats;
  std::vector<NmeaIssue> issues;    ///< the first issues (at most max_issues), for error messages
};

struct NmeaParams {
  std::size_t max_issues = 20;
};

/// Parses a whole NMEA log (CRLF or LF). Pure: the caller reads the file.
/// Epochs are keyed by the time of day in GGA/RMC; VTG joins the current epoch. The date comes
/// from RMC (epochs before the first RMC take its date; midnight rollovers are followed).
/// An epoch with no date at all (a log without RMC) is dated 1970-01-01.
NmeaLog parseNmea(std::string_view text, const NmeaParams& params = {});

/// Validates one sentence ("$GPGGA,...*hh" without line ending). Returns an empty string if the
/// checksum is right, else the reason. Exposed for tests and for the gpsd client's raw stream.
std::string checkSentence(std::string_view sentence);

/// Appends "*hh" to a sentence body that starts with '$' (used by the simulator and tests).
std::string withChecksum(std::string_view body);

}  // namespace monoalt::gps
