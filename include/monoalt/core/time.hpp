// Time conventions: UTC seconds since 1970-01-01 as a double, and the NTSC frame/field periods.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <string>
#include <string_view>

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

struct CivilDate {
  std::int64_t year = 1970;
  unsigned month = 1;
  unsigned day = 1;
};

/// The civil date of days since 1970-01-01 (Howard Hinnant's civil_from_days).
constexpr CivilDate civilFromDays(std::int64_t days) {
  const std::int64_t z = days + 719468;
  const std::int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const std::int64_t doe = z - era * 146097;
  const std::int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const std::int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const std::int64_t mp = (5 * doy + 2) / 153;
  const auto d = static_cast<unsigned>(doy - (153 * mp + 2) / 5 + 1);
  const auto m = static_cast<unsigned>(mp < 10 ? mp + 3 : mp - 9);
  return {yoe + era * 400 + (m <= 2 ? 1 : 0), m, d};
}

/// "2026-12-24T09:47:36.200Z": UTC seconds as ISO 8601, to the millisecond.
inline std::string isoUtc(double utc_s) {
  if (!std::isfinite(utc_s)) return "none";
  const auto ms = static_cast<std::int64_t>(std::floor(utc_s * 1000.0 + 0.5));
  const std::int64_t day_ms = 86'400'000;
  const std::int64_t days = (ms >= 0 ? ms : ms - day_ms + 1) / day_ms;
  const std::int64_t of_day = ms - days * day_ms;
  const CivilDate c = civilFromDays(days);
  char buf[48];
  std::snprintf(buf, sizeof buf, "%04lld-%02u-%02uT%02d:%02d:%02d.%03dZ", static_cast<long long>(c.year), c.month,
                c.day, static_cast<int>(of_day / 3'600'000), static_cast<int>(of_day / 60'000 % 60),
                static_cast<int>(of_day / 1000 % 60), static_cast<int>(of_day % 1000));
  return buf;
}

/// UTC seconds of a civil date and time of day.
constexpr double utcSeconds(int year, int month, int day, double seconds_of_day) {
  return static_cast<double>(daysFromCivil(year, static_cast<unsigned>(month), static_cast<unsigned>(day))) *
             86400.0 +
         seconds_of_day;
}

/// UTC seconds of "2026-12-24T09:47:36.2Z" (ISO 8601: a space may stand for the T, the fraction
/// is optional, the zone is Z, +HH:MM, -HH:MM or absent for UTC) or of plain seconds since
/// 1970-01-01 ("1780000000.5"). Empty on anything else, or on a field out of its range.
std::optional<double> parseUtc(std::string_view text);

}  // namespace monoalt::core
