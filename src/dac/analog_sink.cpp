// AnalogSink base (clamping, neutral on close) and the CSV backend.
#include "monoalt/dac/analog_sink.hpp"

#include <algorithm>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <memory>

#include <unistd.h>

#include "monoalt/control/laws.hpp"

namespace monoalt::dac {
namespace {

// The sink a fatal signal drives neutral; read by the handler, so lock-free.
std::atomic<AnalogSink*> g_armed{nullptr};
static_assert(std::atomic<AnalogSink*>::is_always_lock_free);

extern "C" void onFatalSignal(int sig) {
  const int saved_errno = errno;
  if (AnalogSink* sink = g_armed.exchange(nullptr)) sink->writeNeutralFromSignal();
  errno = saved_errno;
  // SA_RESETHAND restored the default action; the signal, blocked while this runs, is delivered
  // again as soon as it returns (a fault would also recur on the faulting instruction).
  raise(sig);
}

/// A thread's own stack for the fatal-signal handler: a stack overflow is a SIGSEGV on a full
/// stack, where the handler could not run. The handler needs little (one write or one ioctl).
class SignalStack {
public:
  SignalStack() : memory_(std::make_unique<char[]>(kSize)) {
    stack_t ss{};
    ss.ss_sp = memory_.get();
    ss.ss_size = kSize;
    installed_ = sigaltstack(&ss, nullptr) == 0;
  }
  ~SignalStack() {
    if (!installed_) return;
    stack_t off{};
    off.ss_flags = SS_DISABLE;
    sigaltstack(&off, nullptr);
  }
  SignalStack(const SignalStack&) = delete;
  SignalStack& operator=(const SignalStack&) = delete;

private:
  static constexpr std::size_t kSize = 64 * 1024;
  std::unique_ptr<char[]> memory_;
  bool installed_ = false;
};

}  // namespace

void useFatalSignalStack() { thread_local const SignalStack stack; }

void armFatalSignalNeutral(AnalogSink& sink) {
  static const bool installed = [] {
    struct sigaction sa {};
    sa.sa_handler = onFatalSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESETHAND | SA_ONSTACK;
    for (const int sig : {SIGSEGV, SIGBUS, SIGFPE, SIGILL, SIGABRT}) sigaction(sig, &sa, nullptr);
    return true;
  }();
  (void)installed;
  useFatalSignalStack();
  g_armed.store(&sink);
}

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
  AnalogSink* self = this;
  g_armed.compare_exchange_strong(self, nullptr);  // the device is about to go away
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
  fd_ = fileno(file_);
  prepareNeutralLine(core::kNaN);
}

void CsvAnalogSink::prepareNeutralLine(double utc_s) {
  const int next = 1 - neutral_ready_.load();
  NeutralLine& l = neutral_[next];
  const int n = std::snprintf(l.text, sizeof l.text, "%.6f,%s,%.3f,%.3f\n", utc_s,
                              control::modeName(control::Mode::manual), control::kNeutral_v, control::kNeutral_v);
  l.size = n > 0 ? std::min(static_cast<std::size_t>(n), sizeof l.text - 1) : 0;
  neutral_ready_.store(next);
}

void CsvAnalogSink::writeNeutralFromSignal() noexcept {
  if (fd_ < 0) return;
  // Every row was flushed when written (a row being written as the signal came stays cut off).
  const NeutralLine& l = neutral_[neutral_ready_.load()];
  const ssize_t written = ::write(fd_, l.text, l.size);
  (void)written;
}

CsvAnalogSink::~CsvAnalogSink() { close(core::kNaN); }

void CsvAnalogSink::writeRaw(const AnalogSample& s) {
  if (file_ == nullptr) throw DacError(path_ + ": D/A CSV is closed");
  // Flushed per row: a killed daemon leaves every sample it wrote on disk.
  if (std::fprintf(file_, "%.6f,%s,%.3f,%.3f\n", s.utc_s, control::modeName(s.mode), s.pitch_v, s.roll_v) < 0 ||
      std::fflush(file_) != 0) {
    throw DacError(path_ + ": D/A CSV write failed: " + std::strerror(errno));
  }
  prepareNeutralLine(s.utc_s);
}

void CsvAnalogSink::closeRaw() noexcept {
  fd_ = -1;
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
}

}  // namespace monoalt::dac
