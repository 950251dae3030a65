// comedi backend: analog outputs through the device's range tables, and a digital input line.
#include <cerrno>
#include <cstring>
#include <filesystem>

#include <comedilib.h>

#include "monoalt/dac/analog_sink.hpp"

namespace monoalt::dac {
namespace {

std::string comediReason() { return comedi_strerror(comedi_errno()); }

comedi_t* openDevice(const std::string& device) {
  std::error_code ec;
  if (!std::filesystem::exists(device, ec)) throw DacError(device + ": no such comedi device (is the card plugged in and its driver loaded?)");
  comedi_t* dev = comedi_open(device.c_str());
  if (dev == nullptr) throw DacError(device + ": cannot open comedi device: " + comediReason());
  return dev;
}

}  // namespace

struct ComediAnalogSink::Impl {
  comedi_t* dev = nullptr;
  unsigned subdevice = 0;
  struct Channel {
    unsigned index = 0;
    unsigned range = 0;
    comedi_range* table = nullptr;
    lsampl_t maxdata = 0;
    lsampl_t neutral = 0;  ///< 2.5 V in counts, for the fatal-signal handler
  };
  Channel pitch, roll;
};

ComediAnalogSink::ComediAnalogSink(const ComediParams& params) : params_(params), impl_(std::make_unique<Impl>()) {
  // Out-of-range volts map to the range's end rather than wrapping (only matters if clamping failed).
  comedi_set_global_oor_behavior(COMEDI_OOR_NUMBER);
  impl_->dev = openDevice(params.device);
  const int sub = comedi_find_subdevice_by_type(impl_->dev, COMEDI_SUBD_AO, 0);
  if (sub < 0) {
    comedi_close(impl_->dev);
    impl_->dev = nullptr;
    throw DacError(params.device + ": no analog-output subdevice on this comedi device");
  }
  impl_->subdevice = static_cast<unsigned>(sub);
  const int n_channels = comedi_get_n_channels(impl_->dev, impl_->subdevice);
  auto setup = [&](Impl::Channel& c, int channel, const char* key) {
    if (channel < 0 || channel >= n_channels) {
      throw DacError(params.device + ": " + key + " " + std::to_string(channel) + " out of range, subdevice " +
                     std::to_string(sub) + " has " + std::to_string(n_channels) + " channels");
    }
    c.index = static_cast<unsigned>(channel);
    // The smallest range that holds 0-5 V: the RC transmitter's trainer input span.
    const int range = comedi_find_range(impl_->dev, impl_->subdevice, c.index, UNIT_volt, 0.0, 5.0);
    if (range < 0) {
      throw DacError(params.device + ": channel " + std::to_string(channel) + " has no output range covering 0-5 V");
    }
    c.range = static_cast<unsigned>(range);
    c.table = comedi_get_range(impl_->dev, impl_->subdevice, c.index, c.range);
    c.maxdata = comedi_get_maxdata(impl_->dev, impl_->subdevice, c.index);
    if (c.table == nullptr || c.maxdata == 0) {
      throw DacError(params.device + ": cannot read the range table of channel " + std::to_string(channel));
    }
    c.neutral = comedi_from_phys(control::kNeutral_v, c.table, c.maxdata);
  };
  try {
    setup(impl_->pitch, params.pitch_channel, "dac.pitch_channel");
    setup(impl_->roll, params.roll_channel, "dac.roll_channel");
  } catch (...) {
    comedi_close(impl_->dev);
    impl_->dev = nullptr;
    throw;
  }
}

ComediAnalogSink::~ComediAnalogSink() { close(core::kNaN); }

void ComediAnalogSink::writeRaw(const AnalogSample& s) {
  if (impl_->dev == nullptr) throw DacError(params_.device + ": comedi device is closed");
  for (const auto& [c, volts] : {std::pair{&impl_->pitch, s.pitch_v}, std::pair{&impl_->roll, s.roll_v}}) {
    const lsampl_t counts = comedi_from_phys(volts, c->table, c->maxdata);
    if (comedi_data_write(impl_->dev, impl_->subdevice, c->index, c->range, AREF_GROUND, counts) < 0) {
      throw DacError(params_.device + ": write to channel " + std::to_string(c->index) + " failed: " + comediReason());
    }
  }
}

// comedi_data_write is one COMEDI_INSN ioctl on the open device file: no lock, no allocation.
// Not on POSIX's list of async-signal-safe functions, but what it does (ioctl) is.
void ComediAnalogSink::writeNeutralFromSignal() noexcept {
  comedi_t* dev = impl_->dev;
  if (dev == nullptr) return;
  for (const Impl::Channel* c : {&impl_->pitch, &impl_->roll}) {
    comedi_data_write(dev, impl_->subdevice, c->index, c->range, AREF_GROUND, c->neutral);
  }
}

void ComediAnalogSink::closeRaw() noexcept {
  if (impl_->dev != nullptr) comedi_close(impl_->dev);
  impl_->dev = nullptr;
}

struct ComediDigitalInput::Impl {
  std::string device;
  comedi_t* dev = nullptr;
  unsigned subdevice = 0;
  unsigned channel = 0;
};

ComediDigitalInput::ComediDigitalInput(const std::string& device, int channel) : impl_(std::make_unique<Impl>()) {
  impl_->device = device;
  impl_->dev = openDevice(device);
  int sub = comedi_find_subdevice_by_type(impl_->dev, COMEDI_SUBD_DI, 0);
  if (sub < 0) sub = comedi_find_subdevice_by_type(impl_->dev, COMEDI_SUBD_DIO, 0);
  if (sub < 0 || channel < 0 || channel >= comedi_get_n_channels(impl_->dev, static_cast<unsigned>(sub))) {
    comedi_close(impl_->dev);
    throw DacError(device + ": no digital input line " + std::to_string(channel) + " (control.mode_input_channel)");
  }
  impl_->subdevice = static_cast<unsigned>(sub);
  impl_->channel = static_cast<unsigned>(channel);
  if (comedi_get_subdevice_type(impl_->dev, impl_->subdevice) == COMEDI_SUBD_DIO) {
    comedi_dio_config(impl_->dev, impl_->subdevice, impl_->channel, COMEDI_INPUT);
  }
}

ComediDigitalInput::~ComediDigitalInput() {
  if (impl_->dev != nullptr) comedi_close(impl_->dev);
}

bool ComediDigitalInput::read() {
  unsigned bit = 0;
  if (comedi_dio_read(impl_->dev, impl_->subdevice, impl_->channel, &bit) < 0) {
    throw DacError(impl_->device + ": digital input " + std::to_string(impl_->channel) + " read failed: " + comediReason());
  }
  return bit != 0;
}

std::string ComediDigitalInput::describe() const {
  return "comedi:" + impl_->device + " DI " + std::to_string(impl_->channel);
}

}  // namespace monoalt::dac
