// Reader of truth.csv (simulated flights): columns found by header name, unknown ones ignored.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace monoalt::runtime {

struct TruthTable {
  std::vector<std::string> columns;
  std::map<int, std::map<std::string, double>> rows;  ///< frame -> column -> value
  [[nodiscard]] double get(int frame, const std::string& column) const;  ///< NaN if absent
};

/// Returns nullopt if the file is missing (a real flight has none: no warning) or unusable
/// (with a warning naming the file and line). Never fatal.
std::optional<TruthTable> readTruthCsv(const std::string& path, std::string& warning);
/// The same for the file's text; `path` names it in the warning.
std::optional<TruthTable> parseTruthCsv(std::string_view text, const std::string& path, std::string& warning);

}  // namespace monoalt::runtime
