// AnalogSink: the two control voltages (pitch, roll) written to a D/A; backends are a comedi
// card and a CSV file. The base does the safety work once: clamping, NaN -> neutral, neutral on close.
#pragma once

#include <atomic>
#include <cstdio>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>

#include "monoalt/control/supervisor.hpp"

namespace monoalt::dac {

/// A D/A problem; what() is one line naming the device or file.
class DacError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// What reached the hardware, after clamping.
struct AnalogSample {
  double utc_s = core::kNaN;
  control::Mode mode = control::Mode::manual;
  double pitch_v = control::kNeutral_v;
  double roll_v = control::kNeutral_v;
};

class AnalogSink {
public:
  virtual ~AnalogSink() = default;
  AnalogSink() = default;
  AnalogSink(const AnalogSink&) = delete;
  AnalogSink& operator=(const AnalogSink&) = delete;

  /// Clamps both voltages to 0.004-4.996 V (NaN -> 2.5 V) and writes them. Thread-safe.
  /// Throws DacError on a write failure. Writes after close() are ignored.
  AnalogSample write(double utc_s, control::Mode mode, double pitch_v, double roll_v);
  /// Writes neutral 2.5 V on both outputs (MANUAL) and closes. Idempotent, never throws:
  /// it runs on every exit path. Backends call it from their destructor.
  void close(double utc_s) noexcept;
  [[nodiscard]] bool closed() const;
  [[nodiscard]] virtual std::string describe() const = 0;
  /// The last sample written (neutral before the first write).
  [[nodiscard]] AnalogSample last() const;
  /// Neutral on both outputs from a fatal-signal handler: only async-signal-safe calls on the
  /// already-open device or file, with values computed beforehand; no lock, no allocation.
  virtual void writeNeutralFromSignal() noexcept = 0;

protected:
  /// Raw I/O of one clamped sample.
  virtual void writeRaw(const AnalogSample& s) = 0;
  /// Releases the device or file after the neutral sample; must not throw.
  virtual void closeRaw() noexcept {}

private:
  mutable std::mutex mutex_;
  bool closed_ = false;
  AnalogSample last_;
};

/// From now on SIGSEGV, SIGBUS, SIGFPE, SIGILL and SIGABRT drive `sink`'s outputs to neutral
/// 2.5 V before the process dies of the signal (the handler runs once, SA_RESETHAND, then the
/// signal's default action: exit status and core dump as without it). Installs the handlers on
/// the first call; one sink is armed at a time, until its close().
/// The handlers run on a stack of their own (sigaltstack), so that a stack overflow reaches them
/// too: armFatalSignalNeutral gives the calling thread one; every other thread that may overflow
/// calls useFatalSignalStack() once (the daemon's threads do, as they start).
void armFatalSignalNeutral(AnalogSink& sink);
/// Gives the calling thread its fatal-signal stack (64 KiB, freed when the thread ends); again: nothing.
void useFatalSignalStack();

/// CSV file with header "utc,mode,pitch_v,roll_v", one row per write, flushed at once.
class CsvAnalogSink final : public AnalogSink {
public:
  explicit CsvAnalogSink(const std::string& path);
  ~CsvAnalogSink() override;
  [[nodiscard]] std::string describe() const override { return "csv:" + path_; }
  void writeNeutralFromSignal() noexcept override;

protected:
  void writeRaw(const AnalogSample& s) override;
  void closeRaw() noexcept override;

private:
  /// A neutral row at the last sample's time, formatted after every write into the buffer the
  /// signal handler is not pointed at, then published.
  struct NeutralLine {
    char text[80] = {};
    std::size_t size = 0;
  };
  void prepareNeutralLine(double utc_s);
  std::string path_;
  std::FILE* file_ = nullptr;
  int fd_ = -1;
  NeutralLine neutral_[2];
  std::atomic<int> neutral_ready_{0};
};

struct ComediParams {
  std::string device = "/dev/comedi0";
  int pitch_channel = 0;
  int roll_channel = 1;
};

/// A comedi card: the first analog-output subdevice, a range covering 0-5 V on each channel,
/// volts turned into counts with the device's range table and maxdata.
class ComediAnalogSink final : public AnalogSink {
public:
  /// Opens and checks the device; throws DacError "<device>: ..." (missing, not comedi, no AO
  /// subdevice, channel out of range, no 0-5 V range).
  explicit ComediAnalogSink(const ComediParams& params);
  ~ComediAnalogSink() override;
  [[nodiscard]] std::string describe() const override { return "comedi:" + params_.device; }
  void writeNeutralFromSignal() noexcept override;

protected:
  void writeRaw(const AnalogSample& s) override;
  void closeRaw() noexcept override;

private:
  struct Impl;
  ComediParams params_;
  std::unique_ptr<Impl> impl_;
};

/// A digital input line on a comedi card (the mode switch: 1 = AUTO requested).
class ComediDigitalInput {
public:
  /// Opens the device's first digital input (or DIO) subdevice; throws DacError naming it.
  ComediDigitalInput(const std::string& device, int channel);
  ~ComediDigitalInput();
  ComediDigitalInput(const ComediDigitalInput&) = delete;
  ComediDigitalInput& operator=(const ComediDigitalInput&) = delete;
  /// The line's level; throws DacError on a read failure.
  bool read();
  [[nodiscard]] std::string describe() const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace monoalt::dac
