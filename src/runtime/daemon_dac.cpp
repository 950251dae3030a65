// The daemon's D/A: its opening and reopening, each write and the watch that times it, and the mode line.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include "daemon_impl.hpp"

namespace monoalt::runtime {
namespace {

// A D/A write that has not returned for this long hangs in its driver: the outputs are frozen.
constexpr double kDacWriteHang_s = 0.25;

}  // namespace

void Daemon::Impl::openDac() {
  try {
    std::unique_ptr<dac::AnalogSink> s = dac::openAnalogSink(dac_config);
    s->write(now(), control::Mode::manual, control::kNeutral_v, control::kNeutral_v);
    setDac(true, s->describe());
    sink = std::move(s);
    // A crash (SIGSEGV, SIGABRT, ...) from now on leaves the outputs neutral, as SIGTERM does.
    dac::armFatalSignalNeutral(*sink);
    alarms.clear("dac", now());
  } catch (const dac::DacError& e) {
    setDac(false, e.what());
    alarms.raise("dac", e.what(), now());
  }
}

void Daemon::Impl::setDac(bool ok, const std::string& text) {
  std::lock_guard lock(mutex);
  dac_ok = ok;
  dac_text = text;
}

std::int64_t Daemon::Impl::steadyNs(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}

/// How long the D/A write in progress has been running (0: none).
double Daemon::Impl::dacWriteRunning_s() const {
  const std::int64_t since = dac_write_since_ns.load();
  return since == 0 ? 0.0 : 1e-9 * static_cast<double>(steadyNs(Clock::now()) - since);
}

/// Writes one output; a failed write is MANUAL and a reopen. Watched by dacWatchLoop.
void Daemon::Impl::writeDac(const control::ControlOutput& out) {
  struct Watched {
    std::atomic<std::int64_t>& since;
    explicit Watched(std::atomic<std::int64_t>& s) : since(s) {
      since = std::max<std::int64_t>(1, steadyNs(Clock::now()));
    }
    ~Watched() { since = 0; }
    Watched(const Watched&) = delete;
    Watched& operator=(const Watched&) = delete;
  };
  try {
    const Watched watched(dac_write_since_ns);
    sink->write(out.utc_s, out.mode, out.pitch_v, out.roll_v);
  } catch (const dac::DacError& e) {
    alarms.raise("dac", std::string(e.what()) + "; MANUAL, reopening", out.utc_s);
    setDac(false, e.what());
    {
      std::lock_guard lock(mutex);
      ++dac_write_failures;
      dac_last_failure = e.what();
    }
    requestMode(control::Mode::manual, "D/A failure");
    sink.reset();
  }
}

/// A D/A write that does not return (a driver or a USB device that hangs) freezes the outputs
/// at their last voltages and nothing here can unfreeze them: the alarm tells the operator to
/// take over on the transmitter, and the mode goes MANUAL, so that the write after it (if the
/// driver ever returns) is neutral.
void Daemon::Impl::dacWatchLoop(const std::stop_token& stop) {
  bool hung = false;
  std::string dac_where;  // the D/A that hangs
  while (!stop.stop_requested()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    const double running_s = dacWriteRunning_s();
    if (!hung && running_s > kDacWriteHang_s) {
      hung = true;
      std::string where;
      {
        std::lock_guard lock(mutex);
        where = dac_text;
      }
      alarms.raise("dac",
                   where + ": a write has not returned for " + fmt3(running_s) +
                       " s (the driver hangs): the outputs are frozen at their last voltages; take over on "
                       "the transmitter",
                   now());
      setDac(false, where + ": a write hangs");  // AUTO refused until it returns
      requestMode(control::Mode::manual, "D/A write hangs");
      dac_where = where;
    } else if (hung && running_s == 0.0) {
      hung = false;
      setDac(true, dac_where);
      alarms.clear("dac", now());
    }
  }
}

void Daemon::Impl::pollModeLine(ModeLine& m, double utc_s) {
  try {
    if (!m.line && Clock::now() >= m.next_retry) {
      m.next_retry = Clock::now() + std::chrono::seconds(1);
      m.line = dac::openModeInput(dac_config);
      m.level = m.line->read();
      alarms.clear("mode switch", utc_s);
    }
    if (m.line) {
      const bool level = m.line->read();
      if (level != m.level) requestMode(level ? control::Mode::automatic : control::Mode::manual, m.line->describe());
      m.level = level;
    }
  } catch (const dac::DacError& e) {
    alarms.raise("mode switch", e.what(), utc_s);
    m.line.reset();
  }
}

}  // namespace monoalt::runtime
