// The D/A factory: a DacConfig to its backend (comedi card, CSV file).
#include "monoalt/dac/open_analog_sink.hpp"

namespace monoalt::dac {

std::unique_ptr<AnalogSink> openAnalogSink(const DacConfig& config) {
  switch (config.kind) {
    case DacKind::csv:
      if (config.csv_path.empty()) throw DacError("dac.csv_path: required with dac.kind: csv");
      return std::make_unique<CsvAnalogSink>(config.csv_path);
    case DacKind::comedi: break;
  }
  return std::make_unique<ComediAnalogSink>(ComediParams{config.device, config.pitch_channel, config.roll_channel});
}

std::unique_ptr<ComediDigitalInput> openModeInput(const DacConfig& config) {
  if (!config.hasModeInput()) return nullptr;
  return std::make_unique<ComediDigitalInput>(config.device, config.mode_input_channel);
}

}  // namespace monoalt::dac
