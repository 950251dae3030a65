// Time conventions: UTC seconds since 1970-01-01 as a double, and the NTSC frame/field periods.
#pragma once

#include <cstdint>

namespace monoalt::core {

/// NTSC frame period, 1001/30000 s (29.97 Hz).
inline constexpr double kNtscFramePeriod_s = 1001.0 / 30000.0;
/// NTSC field period, 1001/60000 s (59.94 Hz): the bottom field is exposed this long after the top.
inline constexpr double kNtscFieldPeriod_s = 1001.0 / 60000.0;

/// Days since 1970-01-01 of a proleptic Gregorian civil date (Howard Hinnant's algorithm).
constexpr std::int64_t daysFromCivil(std::int64_t y, unsigned m, unsigned d) {
  y -= m <= 2 ? 1 : 0;
  const std::int64_t era = (y >= 0 ? y : y - 399) / 400;
  const auto yoe = static_cast<unsigned>(y - era * 400);
  const unsigned doy = (153 * (m + (m > 2 ? -3 : 9)) + 2) / 5 + d - 1;
  const unsigned doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
  return era * 146097 + static_cast<std::int64_t>(doe) - 719468;
}

/// UTC seconds of a civil date and time of day.
constexpr double utcSeconds(int year, int month, int day, double seconds_of_day) {
  return static_cast<double>(daysFromCivil(year, static_cast<unsigned>(month), static_cast<unsigned>(day))) *
             86400.0 +
         seconds_of_day;
}

}  // namespace monoalt::core
