// NMEA sentence decoding: the envelope (characters, checksum) of every line, then the fields of GGA/RMC/GLL/VTG/ZDA.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "monoalt/core/time.hpp"
#include "monoalt/gps/nmea.hpp"
#include "nmea_detail.hpp"

namespace monoalt::gps {
namespace detail {
namespace {

constexpr double kKnotToMps = 1852.0 / 3600.0;
constexpr double kKmhToMps = 1.0 / 3.6;

struct Check {
  Verdict verdict = Verdict::ok;
  std::string what;
};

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

/// A decoder's position, kept only when the sentence says it is valid and both angles are there.
void takePosition(Sentence& out, bool valid, double lat, double lon) {
  out.position = valid && !std::isnan(lat) && !std::isnan(lon);
  if (!out.position) return;
  out.lat_deg = lat;
  out.lon_deg = lon;
}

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
  takePosition(out, out.quality > 0, lat, lon);
  if (out.position) out.alt_msl_m = alt;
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
  takePosition(out, valid, lat, lon);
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
  takePosition(out, valid, lat, lon);
}

void decodeZda(FieldReader& r, Sentence& out) {
  // time, day, month, year (4 digits), local zone hours, minutes: the time and date are UTC.
  r.requireFields(4);
  if (r.failed()) return;
  out.tod_us = r.timeOfDay(1);
  out.day = r.zdaDate(2);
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

DecodedLine decodeLine(std::string_view line, std::vector<std::string_view>& fields) {
  DecodedLine out;
  Check check = checkEnvelope(line);
  if (check.verdict == Verdict::ok) {
    splitFields(line.substr(1, line.find('*') - 1), fields);
    if (!isAddress(fields[0]))
      check = {Verdict::malformed, "bad address field '" + std::string(fields[0].substr(0, 20)) + "'"};
  }
  if (check.verdict != Verdict::ok) {
    out.verdict = check.verdict;
    out.what = std::move(check.what);
    return out;
  }

  // Talker (2 letters) + type (3 letters); 'P...' is proprietary, '!' is AIS-style data.
  const std::string_view address = fields[0];
  const std::string_view type = address.size() == 5 && address[0] != 'P' ? address.substr(2) : "";
  Sentence& s = out.sentence;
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
    return out;
  }
  out.known = true;

  FieldReader reader(type, fields);
  if (s.kind == Kind::gga) decodeGga(reader, s);
  if (s.kind == Kind::rmc) decodeRmc(reader, s);
  if (s.kind == Kind::vtg) decodeVtg(reader, s);
  if (s.kind == Kind::zda) decodeZda(reader, s);
  if (s.kind == Kind::gll) decodeGll(reader, s);
  if (reader.failed()) {
    out.verdict = reader.verdict();
    out.what = reader.what();
  }
  return out;
}

}  // namespace detail

std::string checkSentence(std::string_view sentence) {
  while (!sentence.empty() && (sentence.back() == '\n' || sentence.back() == '\r')) sentence.remove_suffix(1);
  return detail::checkEnvelope(sentence).what;
}

std::string withChecksum(std::string_view body) {
  // The checksum covers everything between the start character and '*'.
  const std::string_view covered =
      !body.empty() && (body[0] == '$' || body[0] == '!') ? body.substr(1) : body;
  return std::string(body) + detail::formatted("*%02X", detail::xorOf(covered));
}

}  // namespace monoalt::gps
