// openAnalogSink: the D/A a DacConfig names (a comedi card or a CSV file), and the comedi mode
// switch line beside it, picked here so that the daemon only holds settings.
#pragma once

#include <memory>
#include <string>

#include "monoalt/dac/analog_sink.hpp"

namespace monoalt::dac {

enum class DacKind {
  comedi,  ///< analog outputs of a comedi card
  csv,     ///< every sample to a CSV file (replay, tests, machines without a card)
};

/// The D/A (settings `dac.*`, and `control.mode_input_channel` for the mode switch).
struct DacConfig {
  DacKind kind = DacKind::comedi;
  std::string device = "/dev/comedi0";  ///< comedi: the device node
  int pitch_channel = 0;                ///< comedi: analog output channels
  int roll_channel = 1;
  std::string csv_path;                 ///< csv: the file (required)
  int mode_input_channel = -1;          ///< comedi: digital input line of the mode switch, -1: none

  /// A comedi card with a mode switch line configured.
  [[nodiscard]] bool hasModeInput() const { return kind == DacKind::comedi && mode_input_channel >= 0; }
};

/// Opens the D/A. Throws DacError, one line: "dac.csv_path: required with dac.kind: csv", or the
/// backend's own naming the device or file.
std::unique_ptr<AnalogSink> openAnalogSink(const DacConfig& config);

/// Opens the mode switch line, or nullptr when the config has none (`hasModeInput()` false).
/// Throws DacError naming the device.
std::unique_ptr<ComediDigitalInput> openModeInput(const DacConfig& config);

}  // namespace monoalt::dac
