// AnalogSink base (clamping, neutral on close) and the CSV backend.
#include "monoalt/dac/analog_sink.hpp"

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "monoalt/control/laws.hpp"

namespace monoalt::dac {

AnalogSample AnalogSink::write(double utc_s, control::Mode mode, double pitch_v, double roll_v) {
  const AnalogSample s{utc_s, mode, control::clampVoltage(pitch_v), control::clampVoltage(roll_v)};
  std::lock_guard lock(mutex_);
  if (closed_) return last_;
  writeRaw(s);
  last_ = s;
  return s;
}

void AnalogSink::close(double utc_s) noexcept {
  std::lock_guard lock(mutex_);
  if (closed_) return;
  closed_ = true;
  const AnalogSample neutral{utc_s, control::Mode::manual, control::kNeutral_v, control::kNeutral_v};
  try {
    writeRaw(neutral);
    last_ = neutral;
  } catch (...) {
    // Nothing better can be done on the way out; the caller has logged the earlier fault.
  }
  closeRaw();
}

bool AnalogSink::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
}

AnalogSample AnalogSink::last() const {
  std::lock_guard lock(mutex_);
  return last_;
}

CsvAnalogSink::CsvAnalogSink(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "w");
  if (file_ == nullptr) throw DacError(path + ": cannot create D/A CSV: " + std::strerror(errno));
  if (std::fputs("utc,mode,pitch_v,roll_v\n", file_) < 0 || std::fflush(file_) != 0) {
    std::fclose(file_);
    file_ = nullptr;
    throw DacError(path + ": cannot write D/A CSV");
  }
}

CsvAnalogSink::~CsvAnalogSink() { close(core::kNaN); }

void CsvAnalogSink::writeRaw(const AnalogSample& s) {
  if (file_ == nullptr) throw DacError(path_ + ": D/A CSV is closed");
  // Flushed per row: a killed daemon leaves every sample it wrote on disk.
  if (std::fprintf(file_, "%.6f,%s,%.3f,%.3f\n", s.utc_s, control::modeName(s.mode), s.pitch_v, s.roll_v) < 0 ||
      std::fflush(file_) != 0) {
    throw DacError(path_ + ": D/A CSV write failed: " + std::strerror(errno));
  }
}

void CsvAnalogSink::closeRaw() noexcept {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
}

}  // namespace monoalt::dac
