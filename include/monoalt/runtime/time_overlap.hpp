// Whether the GPS fixes and the frames cover the same time: replay and the daemon say when not.
#pragma once

#include <string>
#include <vector>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::runtime {

/// First and last UTC of a stream (NaN when it is empty).
struct TimeSpan {
  double first_utc_s = core::kNaN;
  double last_utc_s = core::kNaN;
};

TimeSpan spanOf(const std::vector<core::GpsFix>& fixes);
TimeSpan spanOf(const std::vector<double>& utc_s);

/// Empty when the spans overlap or either is empty; else one line with both spans in ISO UTC:
/// "the GPS fixes (A to B) and the frames (C to D) do not overlap in time (the fixes begin 24.0 h
/// after the last frame): no pair can have a GPS speed".
std::string timeOverlapProblem(const TimeSpan& fixes, const TimeSpan& frames);

}  // namespace monoalt::runtime
