// Calibration table (SPEC section 6): detected -> actual altitude at the nearest baseline.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace monoalt::altitude {

struct CalibrationRow {
  double baseline_m;
  double detected_m;
  double actual_m;
};

class CalibrationTable {
public:
  CalibrationTable() = default;
  /// Rows in any order; throws std::invalid_argument on NaN, non-positive values or a baseline
  /// group with fewer than 2 rows or repeated detected values.
  explicit CalibrationTable(std::vector<CalibrationRow> rows);

  /// Parses CSV text with header "baseline_m,detected_m,actual_m". Throws std::invalid_argument
  /// whose message starts with "<source>:<line>: " naming the bad line.
  static CalibrationTable parseCsv(std::string_view text, const std::string& source);

  [[nodiscard]] bool empty() const { return groups_.empty(); }
  /// Rows of the baseline closest to baseline_m; linear interpolation of detected -> actual,
  /// linear extrapolation beyond the ends. An empty table returns detected_m unchanged.
  [[nodiscard]] double apply(double baseline_m, double detected_m) const;

  /// Serialises with the header above (used by `monoalt calibrate`).
  [[nodiscard]] std::string toCsv() const;

private:
  struct Group {
    double baseline_m;
    std::vector<CalibrationRow> rows;  // sorted by detected_m
  };
  std::vector<Group> groups_;  // sorted by baseline_m
};

}  // namespace monoalt::altitude
