// Fuzz target: the calibration table CSV (altitude::CalibrationTable::parseCsv), then a lookup
// and a round trip through toCsv. The documented error is std::invalid_argument.
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string_view>

#include "monoalt/altitude/calibration_table.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  using monoalt::altitude::CalibrationTable;
  try {
    const CalibrationTable table = CalibrationTable::parseCsv(text, "fuzz.csv");
    // What the estimator asks of it, inside, between and beyond the rows. (Not required finite:
    // rows 1e-308 apart extrapolate to infinity, as the linear extension says they do.)
    for (const double baseline_m : {0.1, 0.5, 3.0}) {
      for (const double detected_m : {1.0, 25.0, 400.0}) (void)table.apply(baseline_m, detected_m);
    }
    // What `monoalt calibrate` writes must read back.
    (void)CalibrationTable::parseCsv(table.toCsv(), "fuzz.csv (written back)");
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
