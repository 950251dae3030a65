// Fuzz target: the NMEA reader (gps::parseNmea), which never throws and keeps its documented
// invariants whatever the bytes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "monoalt/gps/nmea.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  monoalt::gps::NmeaParams params;
  params.max_issues = 5;
  const monoalt::gps::NmeaLog log = monoalt::gps::parseNmea(text, params);
  if (log.fix_lines.size() != log.fixes.size()) std::abort();
  if (log.issues.size() > params.max_issues) std::abort();
  for (std::size_t i = 1; i < log.fixes.size(); ++i) {
    if (!(log.fixes[i].utc_s > log.fixes[i - 1].utc_s)) std::abort();  // strictly increasing
  }
  (void)monoalt::gps::checkSentence(text.substr(0, text.find('\n')));  // the gpsd client's raw check
  return 0;
}
