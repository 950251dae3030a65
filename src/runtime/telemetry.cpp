// Telemetry CSV formatting.
#include "monoalt/runtime/telemetry.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace monoalt::runtime {

std::string formatValue(double v, int decimals) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  // "-0.000" and "0.000" must not differ between runs that differ only in rounding noise.
  if (buf[0] == '-' && std::strspn(buf + 1, "0.") == std::strlen(buf + 1)) return buf + 1;
  return buf;
}

CsvFile::CsvFile(const std::string& path, const std::string& header) : path_(path) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) throw std::runtime_error(path + ": cannot write (" + std::strerror(errno) + ")");
  writeLine(header);
}

CsvFile::~CsvFile() {
  if (file_ != nullptr) std::fclose(file_);
}

void CsvFile::writeLine(const std::string& line) {
  if (std::fputs(line.c_str(), file_) < 0 || std::fputc('\n', file_) == EOF || std::fflush(file_) != 0) {
    throw std::runtime_error(path_ + ": write failed (" + std::strerror(errno) + ")");
  }
}

namespace {

// Appends ",value"; (avoids `"," + string`, which trips GCC 12's -Wrestrict false positive).
void cell(std::string& row, const std::string& value) {
  row += ',';
  row += value;
}

}  // namespace

std::string altitudeRow(int frame, const altitude::AltitudeSample& s) {
  std::string r = std::to_string(frame);
  cell(r, formatValue(s.utc_s, 6));
  cell(r, s.valid ? "1" : "0");
  cell(r, formatValue(s.direction_deg, 3));
  cell(r, std::to_string(s.feature_blocks));
  cell(r, std::to_string(s.trusted_blocks));
  cell(r, std::to_string(s.direction_blocks));
  cell(r, formatValue(s.disparity_px, 4));
  cell(r, formatValue(s.speed_mps, 4));
  cell(r, formatValue(s.baseline_m, 5));
  cell(r, formatValue(s.altitude_raw_m, 3));
  cell(r, formatValue(s.altitude_m, 3));
  cell(r, formatValue(s.roll_rate_deg_s, 4));
  cell(r, formatValue(s.pitch_rate_deg_s, 4));
  cell(r, formatValue(s.yaw_rate_deg_s, 4));
  cell(r, formatValue(s.height_m, 3));
  cell(r, s.attitude_known ? "1" : "0");
  cell(r, s.yaw_source);
  return r;
}

std::string controlRow(const control::ControlOutput& c, const char* height_used) {
  std::string r = formatValue(c.utc_s, 6);
  cell(r, control::modeName(c.mode));
  cell(r, formatValue(c.delta_h_m, 3));
  cell(r, formatValue(c.pitch_v, 4));
  cell(r, formatValue(c.roll_v, 4));
  cell(r, height_used);
  return r;
}

std::string skylineRow(const session::SkylineSample& s) {
  const bool valid = s.result.valid;
  std::string r = std::to_string(s.frame);
  cell(r, formatValue(s.utc_s, 6));
  cell(r, valid ? "1" : "0");
  cell(r, formatValue(valid ? s.result.roll_deg : core::kNaN, 4));
  cell(r, formatValue(valid ? s.result.horizon_offset_px : core::kNaN, 3));
  cell(r, formatValue(s.result.confidence, 3));
  cell(r, session::skylineReason(s));
  return r;
}

}  // namespace monoalt::runtime
