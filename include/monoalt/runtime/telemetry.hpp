// Telemetry CSV writers (SPEC section 8 columns, fixed formatting so runs are byte-identical).
#pragma once

#include <cstdio>
#include <string>

#include "monoalt/altitude/estimator.hpp"
#include "monoalt/control/supervisor.hpp"
#include "monoalt/session/forward_pipeline.hpp"

namespace monoalt::runtime {

/// Formats a double with printf precision, "nan" for NaN/inf.
std::string formatValue(double v, int decimals);

/// A CSV file opened with its header; every row is flushed so nothing is lost on a crash.
class CsvFile {
public:
  CsvFile(const std::string& path, const std::string& header);
  ~CsvFile();
  CsvFile(const CsvFile&) = delete;
  CsvFile& operator=(const CsvFile&) = delete;
  void writeLine(const std::string& line);
  [[nodiscard]] const std::string& path() const { return path_; }

private:
  std::string path_;
  std::FILE* file_ = nullptr;
};

/// SPEC section 8's columns, then the attitude compensation's (issue 6): the rotation removed,
/// the vertical height and whether the skyline's roll and pitch entered the geometry.
inline constexpr const char* kAltitudeHeader =
    "frame,utc,valid,direction_deg,feature_blocks,trusted_blocks,direction_blocks,disparity_px,speed_mps,"
    "baseline_m,altitude_raw_m,altitude_m,roll_rate_deg_s,pitch_rate_deg_s,yaw_rate_deg_s,height_m,attitude,yaw_source";
/// SPEC section 8's columns, then which height the pitch law used (vertical or depth).
inline constexpr const char* kControlHeader = "utc,mode,delta_h_m,pitch_v,roll_v,height_used";
inline constexpr const char* kSkylineHeader = "frame,utc,valid,roll_deg,horizon_offset_px,confidence,reason";

std::string altitudeRow(int frame, const altitude::AltitudeSample& s);
std::string controlRow(const control::ControlOutput& c, const char* height_used);
/// roll and offset are `nan` when the skyline is invalid; the confidence is always written.
std::string skylineRow(const session::SkylineSample& s);

}  // namespace monoalt::runtime
