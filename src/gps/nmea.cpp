// Strict NMEA 0183 reader: validates every line, decodes GGA/RMC/GLL/VTG/ZDA and groups them into epochs.
#include "monoalt/gps/nmea.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iterator>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "monoalt/core/time.hpp"

namespace monoalt::gps {
namespace {

constexpr double kKnotToMps = 1852.0 / 3600.0;
constexpr double kKmhToMps = 1.0 / 3.6;
constexpr std::int64_t kUsPerS = 1'000'000;
constexpr std::int64_t kUsPerDay = 86'400 * kUsPerS;
// Two epochs more than half a day apart in time of day are taken to straddle midnight.
constexpr std::int64_t kHalfDayUs = kUsPerDay / 2;
constexpr double kInf = std::numeric_limits<double>::infinity();

enum class Verdict { ok, bad_checksum, missing_checksum, malformed, truncated };

struct Check {
  Verdict verdict = Verdict::ok;
  std::string what;
};

std::string formatted(const char* fmt, auto... args) {
  char buf[160];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

int hexValue(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

unsigned xorOf(std::string_view chars) {
  unsigned sum = 0;
  for (const char c : chars) sum ^= static_cast<unsigned char>(c);
  return sum;
}

// Checks what every sentence must have, whatever its type: start character, printable
// characters only, and a two-digit checksum that matches.
Check checkEnvelope(std::string_view s) {
  if (s.empty()) return {Verdict::malformed, "empty sentence"};
  for (std::size_t i = 0; i < s.size(); ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c < 0x20 || c > 0x7e) {
      return {Verdict::malformed, formatted("non-printable byte 0x%02X at column %zu", c, i + 1)};
    }
  }
  if (s[0] != '$' && s[0] != '!') return {Verdict::malformed, "does not start with '$' or '!'"};
  const std::size_t star = s.find('*');
  if (star == std::string_view::npos) return {Verdict::missing_checksum, "missing checksum"};
  const std::string_view digits = s.substr(star + 1);
  if (digits.size() < 2) {
    return {Verdict::truncated, "truncated checksum '*" + std::string(digits) + "'"};
  }
  if (digits.size() > 2) {
    return {Verdict::malformed, "characters after the checksum '*" + std::string(digits.substr(0, 8)) + "'"};
  }
  const int hi = hexValue(digits[0]);
  const int lo = hexValue(digits[1]);
  if (hi < 0 || lo < 0) return {Verdict::malformed, "checksum is not hex '*" + std::string(digits) + "'"};
  const auto got = static_cast<unsigned>(hi * 16 + lo);
  const unsigned computed = xorOf(s.substr(1, star - 1));
  if (got != computed) {
    return {Verdict::bad_checksum, formatted("bad checksum (got %02X, computed %02X)", got, computed)};
  }
  return {};
}

// A field decoder records the first problem and its category; the sentence is then skipped.
class FieldReader {
public:
  FieldReader(std::string_view type, const std::vector<std::string_view>& fields)
      : type_(type), fields_(fields) {}

  [[nodiscard]] bool failed() const { return verdict_ != Verdict::ok; }
  [[nodiscard]] Verdict verdict() const { return verdict_; }
  [[nodiscard]] const std::string& what() const { return what_; }
  [[nodiscard]] std::size_t count() const { return fields_.size() - 1; }  // data fields
  [[nodiscard]] std::string_view at(std::size_t i) const { return i < fields_.size() ? fields_[i] : ""; }

  void fail(Verdict v, const std::string& what) {
    if (failed()) return;
    verdict_ = v;
    what_ = std::string(type_) + ": " + what;
  }

  void requireFields(std::size_t n) {
    if (count() < n) fail(Verdict::truncated, formatted("%zu fields, needs at least %zu", count(), n));
  }

  // Strict decimal: [sign] digits [. digits]; no exponent, blanks, "inf" or "nan".
  static bool isDecimal(std::string_view s, bool allow_sign) {
    std::size_t i = 0;
    if (allow_sign && i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
    std::size_t digits = 0;
    bool dot = false;
    for (; i < s.size(); ++i) {
      if (s[i] >= '0' && s[i] <= '9') {
        ++digits;
      } else if (s[i] == '.' && !dot) {
        dot = true;
      } else {
        return false;
      }
    }
    return digits > 0;
  }

  static int decimals(std::string_view s) {
    const std::size_t dot = s.find('.');
    return dot == std::string_view::npos ? 0 : static_cast<int>(s.size() - dot - 1);
  }

  static double toDouble(std::string_view s) {
    if (!s.empty() && s[0] == '+') s.remove_prefix(1);
    double v = core::kNaN;
    std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::fixed);
    return v;
  }

  /// Optional number: NaN when empty.
  double number(std::size_t i, const char* name, bool allow_sign = false) {
    const std::string_view s = at(i);
    if (s.empty()) return core::kNaN;
    if (!isDecimal(s, allow_sign)) {
      fail(Verdict::malformed, formatted("unparsable %s '%.20s'", name, std::string(s).c_str()));
      return core::kNaN;
    }
    return toDouble(s);
  }

  /// Optional non-negative integer: `fallback` when empty.
  int integer(std::size_t i, const char* name, int fallback) {
    const std::string_view s = at(i);
    if (s.empty()) return fallback;
    int v = 0;
    const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || end != s.data() + s.size() || v < 0) {
      fail(Verdict::malformed, formatted("unparsable %s '%.20s'", name, std::string(s).c_str()));
      return fallback;
    }
    return v;
  }

  /// A unit or indicator letter that must be one of `allowed` when present.
  void letter(std::size_t i, const char* name, std::string_view allowed) {
    const std::string_view s = at(i);
    if (s.empty()) return;
    if (s.size() != 1 || allowed.find(s[0]) == std::string_view::npos) {
      fail(Verdict::malformed, formatted("bad %s '%.20s'", name, std::string(s).c_str()));
    }
  }

  /// hhmmss[.fff...] as integer microseconds of the day, so that "123519.45" stays exact.
  std::optional<std::int64_t> timeOfDay(std::size_t i) {
    const std::string_view s = at(i);
    if (s.empty()) return std::nullopt;
    const auto bad = [&] {
      fail(Verdict::malformed, formatted("unparsable time '%.20s'", std::string(s).c_str()));
      return std::nullopt;
    };
    if (s.size() < 6 || (s.size() > 6 && s[6] != '.')) return bad();
    for (std::size_t k = 0; k < s.size(); ++k) {
      if (k != 6 && (s[k] < '0' || s[k] > '9')) return bad();
    }
    const auto two = [&](std::size_t k) { return (s[k] - '0') * 10 + (s[k + 1] - '0'); };
    const int hh = two(0);
    const int mm = two(2);
    const int ss = two(4);  // 60 is a leap second
    if (hh > 23 || mm > 59 || ss > 60) return bad();
    std::int64_t frac_us = 0;
    if (s.size() > 7) {
      std::int64_t scale = 100'000;
      for (std::size_t k = 7; k < s.size() && k < 13; ++k, scale /= 10) frac_us += (s[k] - '0') * scale;
      if (s.size() > 13 && s[13] >= '5') ++frac_us;  // round to the microsecond
    }
    return ((hh * 60 + mm) * 60 + ss) * kUsPerS + frac_us;
  }

  /// ddmmyy as days since 1970-01-01 (two-digit years: 80-99 -> 19xx, else 20xx).
  std::optional<std::int64_t> date(std::size_t i) {
    const std::string_view s = at(i);
    if (s.empty()) return std::nullopt;
    const auto bad = [&] {
      fail(Verdict::malformed, formatted("unparsable date '%.20s'", std::string(s).c_str()));
      return std::nullopt;
    };
    if (s.size() != 6 || !std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      return bad();
    }
    const auto two = [&](std::size_t k) { return (s[k] - '0') * 10 + (s[k + 1] - '0'); };
    const int yy = two(4);
    const std::optional<std::int64_t> days = civilDay(yy >= 80 ? 1900 + yy : 2000 + yy, two(2), two(0));
    return days ? days : bad();
  }

  /// ZDA's day, month and four-digit year in fields i, i+1, i+2 as days since 1970-01-01.
  std::optional<std::int64_t> zdaDate(std::size_t i) {
    if (at(i).empty() && at(i + 1).empty() && at(i + 2).empty()) return std::nullopt;
    const int day = integer(i, "day", -1);
    const int month = integer(i + 1, "month", -1);
    const int year = integer(i + 2, "year", -1);
    if (failed()) return std::nullopt;
    const std::optional<std::int64_t> days = at(i + 2).size() == 4 ? civilDay(year, month, day) : std::nullopt;
    if (!days) {
      fail(Verdict::malformed, formatted("unparsable date '%.4s,%.4s,%.6s'", std::string(at(i)).c_str(),
                                         std::string(at(i + 1)).c_str(), std::string(at(i + 2)).c_str()));
    }
    return days;
  }

  /// Days since 1970-01-01 of a date that exists, else nothing.
  static std::optional<std::int64_t> civilDay(int year, int month, int day) {
    static constexpr int kDays[] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    const bool leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    if (month < 1 || month > 12) return std::nullopt;
    const int month_days = kDays[month - 1] + (month == 2 && leap ? 1 : 0);
    if (day < 1 || day > month_days) return std::nullopt;
    return core::daysFromCivil(year, static_cast<unsigned>(month), static_cast<unsigned>(day));
  }

  /// (d)ddmm.mmmm plus hemisphere; NaN when both are empty.
  double angle(std::size_t i, bool latitude) {
    const char* name = latitude ? "latitude" : "longitude";
    const std::string_view s = at(i);
    const std::string_view hemi = at(i + 1);
    if (s.empty()) return core::kNaN;
    const std::string_view signs = latitude ? "NS" : "EW";
    if (hemi.size() != 1 || signs.find(hemi[0]) == std::string_view::npos) {
      fail(Verdict::malformed, formatted("bad %s hemisphere '%.20s'", name, std::string(hemi).c_str()));
      return core::kNaN;
    }
    const std::size_t dot = std::min(s.find('.'), s.size());
    const std::size_t max_deg_digits = latitude ? 2 : 3;
    if (!isDecimal(s, false) || dot < 3 || dot - 2 > max_deg_digits) {
      fail(Verdict::malformed, formatted("unparsable %s '%.20s'", name, std::string(s).c_str()));
      return core::kNaN;
    }
    const double degrees = toDouble(s.substr(0, dot - 2));
    const double minutes = toDouble(s.substr(dot - 2));
    const double value = degrees + minutes / 60.0;
    if (minutes >= 60.0 || value > (latitude ? 90.0 : 180.0)) {
      fail(Verdict::malformed, formatted("%s out of range '%.20s'", name, std::string(s).c_str()));
      return core::kNaN;
    }
    return hemi[0] == 'S' || hemi[0] == 'W' ? -value : value;
  }

  /// Course over ground in [0, 360); receivers write 360.0 for north.
  double course(std::size_t i) {
    const double deg = number(i, "course");
    if (std::isnan(deg)) return deg;
    if (deg > 360.0) {
      fail(Verdict::malformed, formatted("course out of range %.2f", deg));
      return core::kNaN;
    }
    return deg >= 360.0 ? 0.0 : deg;
  }

private:
  std::string_view type_;
  const std::vector<std::string_view>& fields_;
  Verdict verdict_ = Verdict::ok;
  std::string what_;
};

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

void decodeGga(FieldReader& r, Sentence& out) {
  // time, lat, N, lon, E, quality, satellites, hdop, altitude (then unit, geoid, ...)
  r.requireFields(9);
  if (r.failed()) return;
  out.tod_us = r.timeOfDay(1);
  const double lat = r.angle(2, true);
  const double lon = r.angle(4, false);
  out.quality = r.integer(6, "fix quality", 0);
  out.satellites = r.integer(7, "satellite count", 0);
  out.hdop = r.number(8, "hdop");
  const double alt = r.number(9, "altitude", true);
  r.letter(10, "altitude unit", "M");
  out.position = out.quality > 0 && !std::isnan(lat) && !std::isnan(lon);
  if (out.position) {
    out.lat_deg = lat;
    out.lon_deg = lon;
    out.alt_msl_m = alt;
  }
}

void decodeRmc(FieldReader& r, Sentence& out) {
  // time, status, lat, N, lon, E, speed kn, course, date (then magvar, E/W, mode, nav status)
  r.requireFields(9);
  if (r.failed()) return;
  out.tod_us = r.timeOfDay(1);
  r.letter(2, "status", "AV");
  const double lat = r.angle(3, true);
  const double lon = r.angle(5, false);
  const double speed_kn = r.number(7, "speed");
  const double course = r.course(8);
  out.day = r.date(9);
  // Field 12 is the NMEA 2.3 mode ('N' = no fix). Field 13, u-blox's navigational status, is
  // always 'V' on u-blox receivers whatever the fix, so it is deliberately ignored.
  r.letter(12, "mode indicator", "ADEFMNPRSU");
  const bool valid = r.at(2) == "A" && r.at(12) != "N";
  out.position = valid && !std::isnan(lat) && !std::isnan(lon);
  if (out.position) {
    out.lat_deg = lat;
    out.lon_deg = lon;
  }
  if (valid && !std::isnan(speed_kn)) {
    out.velocity = true;
    out.speed_mps = speed_kn * kKnotToMps;
    out.course_deg = course;
    out.speed_quantum_mps = std::pow(10.0, -FieldReader::decimals(r.at(7))) * kKnotToMps;
  }
}

void decodeVtg(FieldReader& r, Sentence& out) {
  // NMEA 2+: course T, 'T', course M, 'M', speed kn, 'N', speed km/h, 'K' [, mode].
  // NMEA 1.x wrote the four values without their unit letters.
  const bool legacy = r.count() == 4;
  std::size_t kn = 5;
  std::size_t kmh = 7;
  if (legacy) {
    kn = 3;
    kmh = 4;
  } else {
    r.requireFields(8);
    if (r.failed()) return;
    r.letter(2, "course reference", "T");
    r.letter(4, "course reference", "M");
    r.letter(6, "speed unit", "N");
    r.letter(8, "speed unit", "K");
    r.letter(9, "mode indicator", "ADEFMNPRSU");
  }
  const double course = r.course(1);
  const double speed_kn = r.number(kn, "speed");
  const double speed_kmh = r.number(kmh, "speed");
  if (r.failed() || (!legacy && r.at(9) == "N")) return;
  // Both fields are roundings of one speed: read the finer one (km/h when both have as many
  // decimals; knots when, as on u-blox 8, knots carry one decimal more).
  const double q_kn = std::pow(10.0, -FieldReader::decimals(r.at(kn))) * kKnotToMps;
  const double q_kmh = std::pow(10.0, -FieldReader::decimals(r.at(kmh))) * kKmhToMps;
  if (!std::isnan(speed_kmh) && (std::isnan(speed_kn) || q_kmh <= q_kn)) {
    out.speed_mps = speed_kmh * kKmhToMps;
    out.speed_quantum_mps = q_kmh;
  } else if (!std::isnan(speed_kn)) {
    out.speed_mps = speed_kn * kKnotToMps;
    out.speed_quantum_mps = q_kn;
  } else {
    return;
  }
  out.velocity = true;
  out.course_deg = course;
}

void decodeGll(FieldReader& r, Sentence& out) {
  // lat, N, lon, E, time, status [, mode]; NMEA 1.x wrote the position alone.
  r.requireFields(4);
  if (r.failed()) return;
  const double lat = r.angle(1, true);
  const double lon = r.angle(3, false);
  out.tod_us = r.timeOfDay(5);
  r.letter(6, "status", "AV");
  r.letter(7, "mode indicator", "ADEFMNPRSU");
  const bool valid = (r.count() < 6 || r.at(6) == "A") && r.at(7) != "N";
  out.position = valid && !std::isnan(lat) && !std::isnan(lon);
  if (out.position) {
    out.lat_deg = lat;
    out.lon_deg = lon;
  }
}

void decodeZda(FieldReader& r, Sentence& out) {
  // time, day, month, year (4 digits), local zone hours, minutes: the time and date are UTC.
  r.requireFields(4);
  if (r.failed()) return;
  out.tod_us = r.timeOfDay(1);
  out.day = r.zdaDate(2);
}

/// One receiver epoch while the log is read; dated and checked for order afterwards.
struct Epoch {
  std::int64_t tod_us = 0;
  std::optional<std::int64_t> day;
  std::size_t first_line = 0;
  std::size_t sentences = 0;
  bool gga_seen = false;
  int position_rank = 0;  // of the sentence the position came from: GGA 3, RMC 2, GLL 1
  double speed_quantum_mps = kInf;
  core::GpsFix fix;
};

// Sentences of one epoch may disagree (a chartplotter's RMC can carry an older position than
// its GGA, its GLL another solution). Rules, kept simple: the position comes from GGA when it
// has one (it also carries altitude and quality), else from RMC, else from GLL, so that a log
// keeps to one source from epoch to epoch; speed and course come together from whichever of RMC
// and VTG printed the speed with the finer resolution (the first one on a tie).
void merge(Epoch& e, const Sentence& s) {
  ++e.sentences;
  core::GpsFix& f = e.fix;
  const auto take_position = [&](int rank) {
    if (!s.position || rank <= e.position_rank) return;
    f.lat_deg = s.lat_deg;
    f.lon_deg = s.lon_deg;
    f.has_position = true;
    e.position_rank = rank;
  };
  if (s.kind == Kind::gga && !e.gga_seen) {
    e.gga_seen = true;
    f.quality = s.quality;
    f.satellites = s.satellites;
    f.hdop = s.hdop;
    if (s.position) f.alt_msl_m = s.alt_msl_m;
    take_position(3);
  }
  if (s.kind == Kind::rmc) {
    if (!e.day) e.day = s.day;
    take_position(2);
  }
  if (s.kind == Kind::gll) take_position(1);
  const bool keeps_course = !std::isnan(s.course_deg) || std::isnan(f.course_deg);
  if (s.velocity && s.speed_quantum_mps < e.speed_quantum_mps && keeps_course) {
    f.speed_mps = s.speed_mps;
    f.course_deg = s.course_deg;
    e.speed_quantum_mps = s.speed_quantum_mps;
  }
}

/// The day that puts `tod_us` closest in time to the reference epoch (midnight rollover).
std::int64_t nearestDay(std::int64_t ref_day, std::int64_t ref_tod_us, std::int64_t tod_us) {
  if (tod_us < ref_tod_us - kHalfDayUs) return ref_day + 1;
  if (tod_us > ref_tod_us + kHalfDayUs) return ref_day - 1;
  return ref_day;
}

std::string timeText(std::int64_t tod_us) {
  const std::int64_t ms = tod_us / 1000;
  return formatted("%02d:%02d:%02d.%03d", static_cast<int>(ms / 3'600'000),
                   static_cast<int>(ms / 60'000 % 60), static_cast<int>(ms / 1000 % 60),
                   static_cast<int>(ms % 1000));
}

/// yyyy-mm-dd of days since 1970-01-01.
std::string civilDate(std::int64_t days) {
  const core::CivilDate c = core::civilFromDays(days);
  return formatted("%04d-%02u-%02u", static_cast<int>(c.year), c.month, c.day);
}

/// Time of day alone when both epochs share a day, else with their dates.
std::pair<std::string, std::string> clocks(std::int64_t day_a, std::int64_t tod_a, std::int64_t day_b,
                                           std::int64_t tod_b) {
  if (day_a == day_b) return {timeText(tod_a), timeText(tod_b)};
  return {civilDate(day_a) + " " + timeText(tod_a), civilDate(day_b) + " " + timeText(tod_b)};
}

/// Great-circle distance (haversine on the mean Earth radius): ample for a plausibility bound.
double distanceM(const core::GpsFix& a, const core::GpsFix& b) {
  constexpr double kEarthRadiusM = 6'371'008.8;
  constexpr double kRad = 3.14159265358979323846 / 180.0;
  const double s_lat = std::sin(0.5 * (b.lat_deg - a.lat_deg) * kRad);
  const double s_lon = std::sin(0.5 * (b.lon_deg - a.lon_deg) * kRad);
  const double h = s_lat * s_lat + std::cos(a.lat_deg * kRad) * std::cos(b.lat_deg * kRad) * s_lon * s_lon;
  return 2.0 * kEarthRadiusM * std::asin(std::min(1.0, std::sqrt(h)));
}

struct Implausibility {
  Implausible kind = Implausible::speed;
  std::string what;
};

/// The first bound `f` breaks, against the last accepted fixes with a speed and with a position.
std::optional<Implausibility> implausibility(const core::GpsFix& f, const core::GpsFix* last_speed,
                                             const core::GpsFix* last_position, const PlausibilityParams& p) {
  const bool has_speed = std::isfinite(f.speed_mps);
  if (has_speed && f.speed_mps > p.max_speed_mps) {
    return Implausibility{Implausible::speed, formatted("speed %.1f m/s above %.1f m/s", f.speed_mps, p.max_speed_mps)};
  }
  if (has_speed && last_speed != nullptr) {
    const double dt_s = f.utc_s - last_speed->utc_s;
    const double accel_mps2 = std::abs(f.speed_mps - last_speed->speed_mps) / dt_s;
    if (accel_mps2 > p.max_accel_mps2) {
      return Implausibility{Implausible::acceleration,
                            formatted("speed %.2f m/s %.2f s after %.2f m/s: %.1f m/s2 above %.1f m/s2", f.speed_mps,
                                      dt_s, last_speed->speed_mps, accel_mps2, p.max_accel_mps2)};
    }
  }
  if (f.has_position && last_position != nullptr) {
    const double dt_s = f.utc_s - last_position->utc_s;
    const double jump_m = distanceM(*last_position, f);
    const double limit_m = p.max_speed_mps * dt_s + p.jump_margin_m;
    if (jump_m > limit_m) {
      return Implausibility{Implausible::position_jump,
                            formatted("position moved %.1f m in %.2f s, more than %.1f m", jump_m, dt_s, limit_m)};
    }
  }
  return std::nullopt;
}

void splitFields(std::string_view body, std::vector<std::string_view>& out) {
  out.clear();
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = body.find(',', start);
    out.push_back(
        body.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
}

bool isAddress(std::string_view a) {
  return !a.empty() && std::all_of(a.begin(), a.end(),
                                   [](char c) { return (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9'); });
}

}  // namespace

std::string checkSentence(std::string_view sentence) {
  while (!sentence.empty() && (sentence.back() == '\n' || sentence.back() == '\r')) sentence.remove_suffix(1);
  return checkEnvelope(sentence).what;
}

std::string withChecksum(std::string_view body) {
  // The checksum covers everything between the start character and '*'.
  const std::string_view covered =
      !body.empty() && (body[0] == '$' || body[0] == '!') ? body.substr(1) : body;
  return std::string(body) + formatted("*%02X", xorOf(covered));
}

/// The sentences of a log grouped into epochs (one per fix time), counted in `st`, each bad line
/// noted through `note`.
template <typename Note>
std::vector<Epoch> readEpochs(std::string_view text, NmeaStats& st, Note note) {
  std::vector<Epoch> epochs;
  // VTG carries no time: it joins the epoch opened by the last timed GGA/RMC/GLL, if any.
  constexpr std::size_t kNoEpoch = static_cast<std::size_t>(-1);
  std::size_t current = kNoEpoch;
  // A ZDA before any open epoch: its day and time of day, for the next epoch.
  bool pending_date = false;
  bool gga_or_rmc_seen = false;  // with a time: a GLL-only receiver's GLL opens epochs, others' not
  std::int64_t pending_day = 0;
  std::int64_t pending_tod_us = 0;
  std::vector<std::string_view> fields;

  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t nl = text.find('\n', pos);
    std::string_view line =
        text.substr(pos, nl == std::string_view::npos ? std::string_view::npos : nl - pos);
    pos = nl == std::string_view::npos ? text.size() : nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) continue;
    if (line[0] == '#') {
      ++st.comments;
      continue;
    }
    ++st.lines;

    Check check = checkEnvelope(line);
    if (check.verdict == Verdict::ok) {
      splitFields(line.substr(1, line.find('*') - 1), fields);
      if (!isAddress(fields[0]))
        check = {Verdict::malformed, "bad address field '" + std::string(fields[0].substr(0, 20)) + "'"};
    }
    if (check.verdict != Verdict::ok) {
      switch (check.verdict) {
        case Verdict::bad_checksum:
          ++st.bad_checksum;
          break;
        case Verdict::missing_checksum:
          ++st.missing_checksum;
          break;
        case Verdict::truncated:
          ++st.truncated;
          break;
        default:
          ++st.malformed;
          break;
      }
      note(line_no, check.what);
      continue;
    }

    // Talker (2 letters) + type (3 letters); 'P...' is proprietary, '!' is AIS-style data.
    const std::string_view address = fields[0];
    const std::string_view type = address.size() == 5 && address[0] != 'P' ? address.substr(2) : "";
    Sentence s;
    if (line[0] == '$' && type == "GGA") {
      s.kind = Kind::gga;
    } else if (line[0] == '$' && type == "RMC") {
      s.kind = Kind::rmc;
    } else if (line[0] == '$' && type == "VTG") {
      s.kind = Kind::vtg;
    } else if (line[0] == '$' && type == "ZDA") {
      s.kind = Kind::zda;
    } else if (line[0] == '$' && type == "GLL") {
      s.kind = Kind::gll;
    } else {
      ++st.other_sentences;
      continue;
    }

    FieldReader reader(type, fields);
    if (s.kind == Kind::gga) decodeGga(reader, s);
    if (s.kind == Kind::rmc) decodeRmc(reader, s);
    if (s.kind == Kind::vtg) decodeVtg(reader, s);
    if (s.kind == Kind::zda) decodeZda(reader, s);
    if (s.kind == Kind::gll) decodeGll(reader, s);
    if (reader.failed()) {
      if (reader.verdict() == Verdict::truncated) {
        ++st.truncated;
      } else {
        ++st.malformed;
      }
      note(line_no, reader.what());
      continue;
    }
    ++st.used;

    // VTG carries no time, nor does an NMEA 1.x GLL: they join the open epoch.
    if (s.kind == Kind::vtg || (s.kind == Kind::gll && !s.tod_us)) {
      if (current != kNoEpoch) merge(epochs[current], s);
      continue;
    }
    if (s.kind == Kind::zda) {
      // A date without a fix: it dates the epoch it follows, or else the next one to open (a
      // GGA-only log with ZDA); the epochs around are dated from theirs.
      if (!s.tod_us || !s.day) continue;
      if (current == kNoEpoch) {
        pending_date = true;
        pending_day = *s.day;
        pending_tod_us = *s.tod_us;
      } else if (!epochs[current].day) {
        epochs[current].day = nearestDay(*s.day, *s.tod_us, epochs[current].tod_us);
      }
      continue;
    }
    if (s.kind == Kind::gll && s.tod_us && gga_or_rmc_seen &&
        (current == kNoEpoch || epochs[current].tod_us != *s.tod_us)) {
      // Beside GGA/RMC a GLL only adds to its own epoch: a GLL of another time is a stamp slip
      // (a chartplotter's GLL a second late) or an epoch whose GGA and RMC were lost, where it
      // would open an epoch that the next epoch's VTG joins.
      continue;
    }
    if (!s.tod_us) {
      // A receiver without a fix may omit the time; nothing after it belongs to the last epoch.
      current = kNoEpoch;
      continue;
    }
    if (s.kind != Kind::gll) gga_or_rmc_seen = true;
    if (current == kNoEpoch || epochs[current].tod_us != *s.tod_us) {
      Epoch e;
      e.tod_us = *s.tod_us;
      e.first_line = line_no;
      if (pending_date) e.day = nearestDay(pending_day, pending_tod_us, e.tod_us);
      pending_date = false;
      epochs.push_back(e);
      current = epochs.size() - 1;
    }
    merge(epochs[current], s);
  }

  return epochs;
}

/// Dates the epochs and appends, in time order, their fixes to `log`; an epoch whose time is not
/// after the last accepted one is counted and noted in `order_issues`, not used.
void dateEpochs(std::vector<Epoch>& epochs, const NmeaParams& params, NmeaLog& log,
                std::vector<NmeaIssue>& order_issues) {
  NmeaStats& st = log.stats;
  constexpr std::size_t kNoEpoch = static_cast<std::size_t>(-1);
  // Dates: the epoch's own RMC or ZDA date, else the nearest day to its neighbour (midnight
  // rollover). Epochs before the first date are dated backwards from it. A log without any
  // date takes the day of the frames' UTC that puts its first epoch nearest them, else stays on
  // 1970-01-01.
  std::vector<std::int64_t> days(epochs.size(), 0);
  const auto first_dated =
      std::find_if(epochs.begin(), epochs.end(), [](const Epoch& e) { return e.day.has_value(); });
  auto k = static_cast<std::size_t>(std::distance(epochs.begin(), first_dated));
  log.dated_by = k < epochs.size() ? DateSource::sentences : DateSource::none;
  if (k == epochs.size() && !epochs.empty() && std::isfinite(params.frames_utc_s)) {
    const auto frames_us = static_cast<std::int64_t>(std::llround(params.frames_utc_s * 1e6));
    const std::int64_t frames_day = frames_us >= 0 ? frames_us / kUsPerDay : (frames_us + 1) / kUsPerDay - 1;
    epochs[0].day = nearestDay(frames_day, frames_us - frames_day * kUsPerDay, epochs[0].tod_us);
    log.dated_by = DateSource::frames;
    k = 0;
  }
  if (k < epochs.size()) {
    days[k] = *epochs[k].day;
    for (std::size_t i = k; i-- > 0;)
      days[i] = nearestDay(days[i + 1], epochs[i + 1].tod_us, epochs[i].tod_us);
  }

  std::size_t last = kNoEpoch;  // last accepted epoch
  std::optional<core::GpsFix> last_speed;     // last accepted fix with a speed
  std::optional<core::GpsFix> last_position;  // and with a position
  for (std::size_t i = 0; i < epochs.size(); ++i) {
    Epoch& e = epochs[i];
    if (e.day) {
      days[i] = *e.day;
    } else if (i >= k && i > 0) {
      const std::size_t ref = last != kNoEpoch ? last : i - 1;
      days[i] = nearestDay(days[ref], epochs[ref].tod_us, e.tod_us);
    }
    const std::int64_t utc_us = days[i] * kUsPerDay + e.tod_us;
    if (last != kNoEpoch) {
      const std::int64_t last_utc_us = days[last] * kUsPerDay + epochs[last].tod_us;
      if (utc_us <= last_utc_us) {
        ++st.time_backwards;
        st.used -= e.sentences;  // decoded, but not used
        if (order_issues.size() < params.max_issues) {
          const char* how = utc_us == last_utc_us ? "time repeated" : "time went backwards";
          const auto [now, before] = clocks(days[i], e.tod_us, days[last], epochs[last].tod_us);
          order_issues.push_back(
              {e.first_line, formatted("%s (%s after %s)", how, now.c_str(), before.c_str())});
        }
        continue;
      }
    }
    // Integer microseconds first, one division last: the double is the nearest to the exact time.
    e.fix.utc_s = static_cast<double>(utc_us) / static_cast<double>(kUsPerS);
    if (const auto bad = implausibility(e.fix, last_speed ? &*last_speed : nullptr,
                                        last_position ? &*last_position : nullptr, params.plausibility)) {
      ++st.implausible;
      st.used -= e.sentences;
      ImplausibleEpochs& kind = log.implausible[static_cast<std::size_t>(bad->kind)];
      if (kind.count++ == 0) kind.first = {e.first_line, bad->what};
      continue;
    }
    last = i;
    if (std::isfinite(e.fix.speed_mps)) last_speed = e.fix;
    if (e.fix.has_position) last_position = e.fix;
    log.fixes.push_back(e.fix);
    log.fix_lines.push_back(e.first_line);
  }

}

NmeaLog parseNmea(std::string_view text, const NmeaParams& params) {
  NmeaLog log;
  NmeaStats& st = log.stats;
  std::vector<NmeaIssue> line_issues;
  const auto note = [&](std::size_t line, std::string what) {
    if (line_issues.size() < params.max_issues) line_issues.push_back({line, std::move(what)});
  };

  std::vector<Epoch> epochs = readEpochs(text, st, note);
  std::vector<NmeaIssue> order_issues;
  dateEpochs(epochs, params, log, order_issues);

  std::merge(line_issues.begin(), line_issues.end(), order_issues.begin(), order_issues.end(),
             std::back_inserter(log.issues),
             [](const NmeaIssue& a, const NmeaIssue& b) { return a.line < b.line; });
  if (log.issues.size() > params.max_issues) log.issues.resize(params.max_issues);
  return log;
}

}  // namespace monoalt::gps
