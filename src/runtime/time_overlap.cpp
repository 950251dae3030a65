// The GPS fixes' time span against the frames': one line that says how far apart they are.
#include "monoalt/runtime/time_overlap.hpp"

#include <cmath>
#include <cstdio>

#include "monoalt/core/time.hpp"

namespace monoalt::runtime {

TimeSpan spanOf(const std::vector<core::GpsFix>& fixes) {
  if (fixes.empty()) return {};
  return {fixes.front().utc_s, fixes.back().utc_s};
}

TimeSpan spanOf(const std::vector<double>& utc_s) {
  if (utc_s.empty()) return {};
  return {utc_s.front(), utc_s.back()};
}

namespace {

/// "1 day", "3.2 h", "12 min", "4.5 s"
std::string duration(double s) {
  char buf[32];
  if (s >= 86400.0) {
    std::snprintf(buf, sizeof buf, "%.1f days", s / 86400.0);
  } else if (s >= 3600.0) {
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600.0);
  } else if (s >= 60.0) {
    std::snprintf(buf, sizeof buf, "%.1f min", s / 60.0);
  } else {
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  }
  return buf;
}

}  // namespace

std::string timeOverlapProblem(const TimeSpan& fixes, const TimeSpan& frames) {
  const bool known = std::isfinite(fixes.first_utc_s) && std::isfinite(fixes.last_utc_s) &&
                     std::isfinite(frames.first_utc_s) && std::isfinite(frames.last_utc_s);
  if (!known) return "";
  const bool after = fixes.first_utc_s > frames.last_utc_s;
  const bool before = fixes.last_utc_s < frames.first_utc_s;
  if (!after && !before) return "";
  const double gap_s = after ? fixes.first_utc_s - frames.last_utc_s : frames.first_utc_s - fixes.last_utc_s;
  const bool one = fixes.first_utc_s == fixes.last_utc_s;  // a live GPS: the fix just received
  const std::string gps = one ? "the GPS fix (" + core::isoUtc(fixes.first_utc_s) + ")"
                              : "the GPS fixes (" + core::isoUtc(fixes.first_utc_s) + " to " +
                                    core::isoUtc(fixes.last_utc_s) + ")";
  const std::string which = one ? "the fix is " : after ? "the fixes begin " : "the fixes end ";
  return gps + " and the frames (" + core::isoUtc(frames.first_utc_s) + " to " + core::isoUtc(frames.last_utc_s) +
         ") do not overlap in time (" + which + duration(gap_s) +
         (after ? " after the last frame" : " before the first frame") + "): no pair can have a GPS speed";
}

}  // namespace monoalt::runtime
