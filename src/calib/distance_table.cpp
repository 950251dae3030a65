// Calibration table rows from target pairs, measured with the downward pipeline's own stages.
#include "monoalt/calib/distance_table.hpp"

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <tuple>

namespace monoalt::calib {

namespace {

std::string trim(std::string s) {
  const auto b = s.find_first_not_of(" \t\r");
  const auto e = s.find_last_not_of(" \t\r");
  return b == std::string::npos ? std::string() : s.substr(b, e - b + 1);
}

std::vector<std::string> splitComma(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  for (std::string cell; std::getline(ss, cell, ',');) out.push_back(trim(cell));
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

std::vector<TargetPair> parsePairsCsv(std::string_view text, const std::string& source) {
  if (text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);
  std::istringstream in{std::string(text)};
  std::string line;
  int n = 0;
  auto fail = [&](const std::string& what) {
    return std::invalid_argument(source + ":" + std::to_string(n) + ": " + what);
  };
  ++n;
  if (!std::getline(in, line) || trim(line) != "first,second,baseline_m,actual_m") {
    throw fail("expected header \"first,second,baseline_m,actual_m\"");
  }
  std::vector<TargetPair> pairs;
  while (std::getline(in, line)) {
    ++n;
    if (trim(line).empty()) continue;
    const std::vector<std::string> cells = splitComma(line);
    if (cells.size() != 4) throw fail("expected 4 columns, got " + std::to_string(cells.size()));
    TargetPair p{cells[0], cells[1], 0.0, 0.0, n};
    if (p.first.empty() || p.second.empty()) throw fail("an image path is empty");
    for (const auto& [name, cell, out] : {std::tuple{"baseline_m", cells[2], &p.baseline_m},
                                          std::tuple{"actual_m", cells[3], &p.actual_m}}) {
      char* end = nullptr;
      *out = std::strtod(cell.c_str(), &end);
      if (cell.empty() || end != cell.c_str() + cell.size() || !std::isfinite(*out) || !(*out > 0.0)) {
        throw fail(std::string(name) + " must be a positive number, got '" + cell + "'");
      }
    }
    pairs.push_back(p);
  }
  if (pairs.empty()) throw fail("no pairs");
  return pairs;
}

PairMeasurement measurePair(const cv::Mat& first, const cv::Mat& second, double baseline_m,
                            const vision::MotionParams& motion, const altitude::DisparityParams& disparity,
                            double focal_length_px, cv::Point2d principal_point_px) {
  PairMeasurement m;
  if (first.size() != second.size()) {
    m.why = "the images differ in size";
    return m;
  }
  vision::MotionAnalyser analyser(motion);
  const vision::MotionField& field = analyser.analyse(first, second);
  if (!field.direction.valid) {
    m.why = "no valid direction (" + std::to_string(field.trusted_blocks) + " trusted blocks, " +
            std::to_string(field.direction.valid_sectors) + " valid sectors)";
    return m;
  }
  const altitude::DisparityResult d = altitude::estimateDisparity(field, principal_point_px, disparity);
  if (!d.valid || !(d.disparity_px > 0.0)) {
    m.why = "no disparity";
    return m;
  }
  m.valid = true;
  m.disparity_px = d.disparity_px;
  m.detected_m = focal_length_px * baseline_m / d.disparity_px;  // eq. 3
  return m;
}

}  // namespace monoalt::calib
