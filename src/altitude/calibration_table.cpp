// Calibration table (SPEC section 6, paper section 4): detected -> actual distance per baseline.
#include "monoalt/altitude/calibration_table.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <limits>
#include <map>
#include <stdexcept>
#include <system_error>
#include <utility>

namespace monoalt::altitude {

namespace {

constexpr std::string_view kHeader = "baseline_m,detected_m,actual_m";
constexpr std::size_t kColumns = 3;
constexpr std::string_view kColumnNames[kColumns] = {"baseline_m", "detected_m", "actual_m"};

std::string_view trim(std::string_view s) {
  constexpr std::string_view kSpace = " \t\r\n\f\v";
  const auto first = s.find_first_not_of(kSpace);
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(kSpace);
  return s.substr(first, last - first + 1);
}

[[noreturn]] void fail(const std::string& source, std::size_t line, const std::string& what) {
  throw std::invalid_argument(source + ":" + std::to_string(line) + ": " + what);
}

// Checks what both the constructor and the parser require of one value; returns the problem or
// an empty string.
std::string valueProblem(std::string_view name, double v) {
  if (std::isnan(v)) return std::string(name) + " is NaN";
  if (!std::isfinite(v)) return std::string(name) + " is infinite";
  if (v <= 0.0) return std::string(name) + " must be positive";
  return {};
}

std::string formatNumber(double v) {
  // Shortest text that parses back to the same double, so toCsv() round-trips exactly and
  // "0.2" stays "0.2" rather than 0.20000000000000001.
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

}  // namespace

CalibrationTable::CalibrationTable(std::vector<CalibrationRow> rows) {
  for (const auto& r : rows) {
    for (const auto& [name, v] : {std::pair{kColumnNames[0], r.baseline_m},
                                  std::pair{kColumnNames[1], r.detected_m},
                                  std::pair{kColumnNames[2], r.actual_m}}) {
      if (auto problem = valueProblem(name, v); !problem.empty()) {
        throw std::invalid_argument("calibration table: " + problem);
      }
    }
  }
  // Groups are the baselines exactly as written: the paper measured at discrete baselines
  // (every 2 cm) and "closest baseline" picks one of them, it does not blend neighbours.
  std::map<double, std::vector<CalibrationRow>> by_baseline;
  for (const auto& r : rows) by_baseline[r.baseline_m].push_back(r);

  groups_.reserve(by_baseline.size());
  for (auto& [baseline_m, group_rows] : by_baseline) {
    const std::string where = "calibration table: baseline " + formatNumber(baseline_m);
    if (group_rows.size() < 2) {
      throw std::invalid_argument(where + " has fewer than 2 rows (cannot interpolate)");
    }
    std::stable_sort(group_rows.begin(), group_rows.end(),
                     [](const CalibrationRow& a, const CalibrationRow& b) {
                       return a.detected_m < b.detected_m;
                     });
    for (std::size_t i = 1; i < group_rows.size(); ++i) {
      if (group_rows[i].detected_m == group_rows[i - 1].detected_m) {
        throw std::invalid_argument(where + " repeats detected_m " +
                                    formatNumber(group_rows[i].detected_m));
      }
    }
    groups_.push_back(Group{baseline_m, std::move(group_rows)});
  }
}

CalibrationTable CalibrationTable::parseCsv(std::string_view text, const std::string& source) {
  // Strip a UTF-8 byte-order mark: spreadsheets write one and it is not part of the header.
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);

  std::vector<CalibrationRow> rows;
  std::vector<std::size_t> row_lines;  // line number of each row, for error messages
  bool have_header = false;
  std::size_t line_no = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t eol = text.find('\n', pos);
    const std::size_t end = eol == std::string_view::npos ? text.size() : eol;
    const std::string_view line = trim(text.substr(pos, end - pos));  // also drops CR of CRLF
    pos = end + 1;
    ++line_no;
    if (line.empty()) continue;

    // Split into cells, each trimmed so "0.20, 25.1, 25" is accepted like the header.
    std::vector<std::string_view> cells;
    std::size_t start = 0;
    while (true) {
      const std::size_t comma = line.find(',', start);
      cells.push_back(trim(line.substr(start, comma == std::string_view::npos
                                                  ? std::string_view::npos
                                                  : comma - start)));
      if (comma == std::string_view::npos) break;
      start = comma + 1;
    }

    if (!have_header) {
      bool ok = cells.size() == kColumns;
      for (std::size_t i = 0; ok && i < kColumns; ++i) ok = cells[i] == kColumnNames[i];
      if (!ok) {
        fail(source, line_no,
             "unknown header '" + std::string(line) + "' (expected '" + std::string(kHeader) + "')");
      }
      have_header = true;
      continue;
    }

    if (cells.size() != kColumns) {
      fail(source, line_no,
           "expected " + std::to_string(kColumns) + " columns, found " + std::to_string(cells.size()));
    }
    double values[kColumns] = {};
    for (std::size_t i = 0; i < kColumns; ++i) {
      const std::string_view cell = cells[i];
      const char* first = cell.data();
      const char* last = cell.data() + cell.size();
      const auto [ptr, ec] = std::from_chars(first, last, values[i]);
      if (cell.empty() || ec != std::errc() || ptr != last) {
        fail(source, line_no,
             "bad number '" + std::string(cell) + "' in column " + std::string(kColumnNames[i]));
      }
      if (auto problem = valueProblem(kColumnNames[i], values[i]); !problem.empty()) {
        fail(source, line_no, problem);
      }
    }
    rows.push_back(CalibrationRow{values[0], values[1], values[2]});
    row_lines.push_back(line_no);
  }
  if (!have_header) {
    fail(source, line_no == 0 ? 1 : line_no, "missing header '" + std::string(kHeader) + "'");
  }

  // Group checks here rather than only in the constructor, so the message names the line.
  std::map<double, std::vector<std::size_t>> by_baseline;  // baseline -> row indices
  for (std::size_t i = 0; i < rows.size(); ++i) by_baseline[rows[i].baseline_m].push_back(i);
  for (const auto& [baseline_m, idx] : by_baseline) {
    if (idx.size() < 2) {
      fail(source, row_lines[idx.front()],
           "baseline " + formatNumber(baseline_m) + " has only this row (need at least 2)");
    }
    std::map<double, std::size_t> seen;  // detected -> first line
    for (const std::size_t i : idx) {
      const auto [it, inserted] = seen.emplace(rows[i].detected_m, row_lines[i]);
      if (!inserted) {
        fail(source, row_lines[i],
             "duplicate detected_m " + formatNumber(rows[i].detected_m) + " for baseline " +
                 formatNumber(baseline_m) + " (first on line " + std::to_string(it->second) + ")");
      }
    }
  }
  return CalibrationTable(std::move(rows));
}

double CalibrationTable::apply(double baseline_m, double detected_m) const {
  if (groups_.empty()) return detected_m;  // no table configured: identity
  if (std::isnan(baseline_m) || std::isnan(detected_m)) return std::numeric_limits<double>::quiet_NaN();

  // Nearest baseline (paper section 4: "the corresponding value ... with the closest
  // baseline"); a tie goes to the smaller baseline.
  const auto upper = std::lower_bound(
      groups_.begin(), groups_.end(), baseline_m,
      [](const Group& g, double b) { return g.baseline_m < b; });
  const Group* group = nullptr;
  if (upper == groups_.begin()) {
    group = &groups_.front();
  } else if (upper == groups_.end()) {
    group = &groups_.back();
  } else {
    const Group& lo = *(upper - 1);
    const Group& hi = *upper;
    group = (hi.baseline_m - baseline_m < baseline_m - lo.baseline_m) ? &hi : &lo;
  }

  // Piecewise-linear in detected; beyond the ends the end segments are extended, since the
  // lens bias they describe keeps its trend a little past the measured 20-40 m.
  const auto& rows = group->rows;
  auto seg = std::upper_bound(rows.begin(), rows.end(), detected_m,
                              [](double d, const CalibrationRow& r) { return d < r.detected_m; });
  std::size_t i1 = static_cast<std::size_t>(seg - rows.begin());
  i1 = std::clamp<std::size_t>(i1, 1, rows.size() - 1);
  const CalibrationRow& a = rows[i1 - 1];
  const CalibrationRow& b = rows[i1];
  if (detected_m == b.detected_m) return b.actual_m;  // exact at the nodes, both ends
  const double t = (detected_m - a.detected_m) / (b.detected_m - a.detected_m);
  return a.actual_m + t * (b.actual_m - a.actual_m);
}

std::string CalibrationTable::toCsv() const {
  std::string out(kHeader);
  out += '\n';
  for (const auto& g : groups_) {
    for (const auto& r : g.rows) {
      out += formatNumber(r.baseline_m);
      out += ',';
      out += formatNumber(r.detected_m);
      out += ',';
      out += formatNumber(r.actual_m);
      out += '\n';
    }
  }
  return out;
}

}  // namespace monoalt::altitude
