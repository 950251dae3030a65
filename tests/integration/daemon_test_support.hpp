// What the daemon's integration tests share: the simulated flight, gpsfake, `ctl`, and readers of the status and D/A.
#pragma once

#include <chrono>
#include <cstddef>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "support/child_process.hpp"
#include "support/process.hpp"

namespace monoalt::test {

/// The simulated flight, made once per test process: 12 s at 30 m over a textured town, H.264
/// (cheap to decode). Each test has its own copy: ctest runs each test in its own process, and
/// a shared one could be rewritten under a running daemon.
const std::string& flightBundle();

bool tcpAccepts(int port);

CommandResult ctl(const std::string& socket, const std::string& request);

/// Polls `ctl status` until `pred(status text)` holds or the timeout passes; returns the last text.
template <typename Pred>
std::string waitStatus(const std::string& socket, double timeout_s, Pred pred) {
  using namespace std::chrono_literals;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  std::string last;
  while (std::chrono::steady_clock::now() < deadline) {
    const CommandResult r = ctl(socket, "status");
    last = r.output;
    if (r.exit_code == 0 && pred(last)) return last;
    std::this_thread::sleep_for(100ms);
  }
  return last;
}

double statusNumber(const std::string& text, const std::string& pattern);

struct DacRow {
  double utc_s;
  std::string mode;
  double pitch_v, roll_v;
};

std::vector<DacRow> readDac(const std::string& path);

/// The session utc of the first log line matching `pattern` after the line matching `after`.
double logUtc(const std::string& log, const std::string& after, const std::string& pattern);

/// With the fixes from the bundle's NMEA log: waits for a fresh fix, then asks for AUTO. The log's
/// fixes are on the frames' time line from the first frame on: AUTO is granted as soon as a pair
/// has an altitude (a loaded machine may need a few more frames for that). A missing fix is a
/// test failure and an empty result.
CommandResult autoOnceTheLogHasAFix(const std::string& socket, const std::string& log);

/// gpsfake serving `nmea` once, one sentence every `cycle_s` (the default keeps the log's own time
/// for 10 Hz epochs of 3 sentences), on 127.0.0.1:`port`, once it accepts connections (nullptr
/// and a test failure if it never does).
std::unique_ptr<ChildProcess> startGpsfake(const std::string& nmea, int port, const std::string& log,
                                           const std::string& cycle_s = "0.0333");

std::vector<std::string> gpsfakeDaemon(const std::string& flight, const std::string& dir, int port);

/// Every D/A sample within 0.004-4.996 V, and neutral MANUAL in each row from `from_utc_s` to
/// `until_utc_s`; the number of such rows.
std::size_t expectNeutralManualBetween(const std::vector<DacRow>& rows, double from_utc_s, double until_utc_s);

}  // namespace monoalt::test
