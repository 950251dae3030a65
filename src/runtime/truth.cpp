// truth.csv reader: tolerant, because truth only feeds the summary and the plot.
#include "monoalt/runtime/truth.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "monoalt/runtime/text_file.hpp"

namespace monoalt::runtime {
namespace {

std::vector<std::string> splitCsv(std::string line) {
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  std::vector<std::string> out;
  if (line.empty()) return out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) {
    while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
    out.push_back(cell);
  }
  return out;
}

}  // namespace

double TruthTable::get(int frame, const std::string& column) const {
  auto r = rows.find(frame);
  if (r == rows.end()) return std::numeric_limits<double>::quiet_NaN();
  auto c = r->second.find(column);
  return c == r->second.end() ? std::numeric_limits<double>::quiet_NaN() : c->second;
}

std::optional<TruthTable> readTruthCsv(const std::string& path, std::string& warning) {
  if (!std::filesystem::exists(path)) return std::nullopt;
  std::string text;
  try {
    text = readTextFile(path, "truth file");
  } catch (const std::runtime_error& e) {
    warning = std::string(e.what()) + ", truth ignored";
    return std::nullopt;
  }
  return parseTruthCsv(text, path, warning);
}

std::optional<TruthTable> parseTruthCsv(std::string_view text, const std::string& path, std::string& warning) {
  std::istringstream in{std::string(text)};
  std::string line;
  if (!std::getline(in, line)) {
    warning = path + ": empty truth file ignored";
    return std::nullopt;
  }
  TruthTable t;
  t.columns = splitCsv(line);
  std::size_t frame_col = t.columns.size();
  for (std::size_t i = 0; i < t.columns.size(); ++i) {
    if (t.columns[i] == "frame") frame_col = i;
  }
  if (frame_col == t.columns.size()) {
    warning = path + ":1: no 'frame' column, truth ignored";
    return std::nullopt;
  }
  std::size_t line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    const auto cells = splitCsv(line);
    if (cells.empty()) continue;
    if (cells.size() != t.columns.size()) {
      warning = path + ":" + std::to_string(line_no) + ": wrong column count, truth ignored";
      return std::nullopt;
    }
    char* end = nullptr;
    const long frame = std::strtol(cells[frame_col].c_str(), &end, 10);
    if (end == cells[frame_col].c_str()) {
      warning = path + ":" + std::to_string(line_no) + ": bad frame number, truth ignored";
      return std::nullopt;
    }
    auto& row = t.rows[static_cast<int>(frame)];
    for (std::size_t i = 0; i < cells.size(); ++i) {
      if (i == frame_col) continue;
      // "nan" parses as NaN; an empty or non-numeric cell is unknown too, never 0.
      char* cell_end = nullptr;
      const double v = std::strtod(cells[i].c_str(), &cell_end);
      row[t.columns[i]] = cell_end == cells[i].c_str() ? std::numeric_limits<double>::quiet_NaN() : v;
    }
  }
  return t;
}

}  // namespace monoalt::runtime
