#include "monoalt/core/time.hpp"

#include <charconv>
#include <cctype>

namespace monoalt::core {
namespace {

/// Reads exactly `digits` decimal digits at `pos`; advances it.
std::optional<int> fixedDigits(std::string_view s, std::size_t& pos, int digits) {
  if (pos + static_cast<std::size_t>(digits) > s.size()) return std::nullopt;
  int v = 0;
  for (int i = 0; i < digits; ++i) {
    const char c = s[pos + static_cast<std::size_t>(i)];
    if (std::isdigit(static_cast<unsigned char>(c)) == 0) return std::nullopt;
    v = v * 10 + (c - '0');
  }
  pos += static_cast<std::size_t>(digits);
  return v;
}

bool expect(std::string_view s, std::size_t& pos, char c) {
  if (pos >= s.size() || s[pos] != c) return false;
  ++pos;
  return true;
}

std::optional<double> parseSeconds(std::string_view s) {
  if (s.empty() || std::isdigit(static_cast<unsigned char>(s.front())) == 0) return std::nullopt;
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v, std::chars_format::fixed);
  if (ec != std::errc() || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

}  // namespace

std::optional<double> parseUtc(std::string_view text) {
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.front())) != 0) text.remove_prefix(1);
  while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back())) != 0) text.remove_suffix(1);
  if (text.find('-') == std::string_view::npos || text.size() < 19) return parseSeconds(text);
  std::size_t p = 0;
  const auto year = fixedDigits(text, p, 4);
  if (!year || !expect(text, p, '-')) return std::nullopt;
  const auto month = fixedDigits(text, p, 2);
  if (!month || !expect(text, p, '-')) return std::nullopt;
  const auto day = fixedDigits(text, p, 2);
  if (!day || p >= text.size() || (text[p] != 'T' && text[p] != 't' && text[p] != ' ')) return std::nullopt;
  ++p;
  const auto hour = fixedDigits(text, p, 2);
  if (!hour || !expect(text, p, ':')) return std::nullopt;
  const auto minute = fixedDigits(text, p, 2);
  if (!minute || !expect(text, p, ':')) return std::nullopt;
  const auto second = fixedDigits(text, p, 2);
  if (!second) return std::nullopt;
  double fraction = 0.0;
  if (p < text.size() && (text[p] == '.' || text[p] == ',')) {
    ++p;
    double scale = 0.1;
    const std::size_t first = p;
    while (p < text.size() && std::isdigit(static_cast<unsigned char>(text[p])) != 0) {
      fraction += (text[p] - '0') * scale;
      scale /= 10.0;
      ++p;
    }
    if (p == first) return std::nullopt;
  }
  int zone_s = 0;
  if (p < text.size()) {
    const char z = text[p++];
    if (z == 'Z' || z == 'z') {
      // UTC
    } else if (z == '+' || z == '-') {
      const auto zh = fixedDigits(text, p, 2);
      if (!zh) return std::nullopt;
      expect(text, p, ':');
      const auto zm = fixedDigits(text, p, 2);
      if (!zm || *zh > 23 || *zm > 59) return std::nullopt;
      zone_s = (z == '+' ? 1 : -1) * (*zh * 3600 + *zm * 60);
    } else {
      return std::nullopt;
    }
  }
  if (p != text.size()) return std::nullopt;
  const int days_in_month[] = {31, 29, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  if (*month < 1 || *month > 12 || *day < 1 || *day > days_in_month[*month - 1] || *hour > 23 || *minute > 59 ||
      *second > 60) {
    return std::nullopt;
  }
  const bool leap = (*year % 4 == 0 && *year % 100 != 0) || *year % 400 == 0;
  if (*month == 2 && *day == 29 && !leap) return std::nullopt;
  const double of_day = *hour * 3600.0 + *minute * 60.0 + *second + fraction;
  return utcSeconds(*year, *month, *day, of_day) - zone_s;
}

}  // namespace monoalt::core
