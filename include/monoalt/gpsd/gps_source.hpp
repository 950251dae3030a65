// GpsSource: where the daemon's GPS fixes come from, a running gpsd or an NMEA log played on a
// clock, picked from a GpsConfig here; the backends are gpsd_client.hpp and nmea_log_source.hpp.
#pragma once

#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gps/nmea.hpp"

namespace monoalt::gpsd {

/// A GPS source that cannot be opened; what() is one line naming the file or key.
class GpsSourceError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// What one poll brought.
struct GpsPoll {
  /// Fix updates, in arrival order. gpsd sends a TPV per sentence, so one epoch (one utc_s)
  /// arrives several times, each time more complete: a fix with the same utc_s as the previous
  /// one replaces it. The last TPV of an epoch carries what the NMEA reader makes of it.
  std::vector<core::GpsFix> fixes;
  std::vector<std::string> nmea;  ///< raw sentences as received, without line ending
  bool connected = false;         ///< the source delivers (connected to gpsd, a log open)
  std::string error;              ///< a connection problem in this poll (one line, names host:port)
  std::string warning;            ///< something the operator should know, said once (one line)
};

class GpsSource {
public:
  virtual ~GpsSource() = default;
  GpsSource() = default;
  GpsSource(const GpsSource&) = delete;
  GpsSource& operator=(const GpsSource&) = delete;

  /// Whatever arrives within `timeout_s` (it returns sooner once something has). Never throws
  /// for a lost link: that comes back in GpsPoll::error.
  virtual GpsPoll poll(double timeout_s) = 0;
  [[nodiscard]] virtual bool connected() const = 0;
  [[nodiscard]] virtual std::string describe() const = 0;  ///< "gpsd://host:port", "nmea:PATH"
  /// A recorded source's first and last fix times (UTC s); NaN for a live one.
  [[nodiscard]] virtual std::pair<double, double> recordedSpan() const { return {core::kNaN, core::kNaN}; }
};

/// The time a log plays on, injected so that playback can be tested on a fake clock: the daemon
/// passes its session clock (the bundle's recorded time with --from-bundle).
struct LogClock {
  std::function<double()> now_utc_s;
  /// Waits about this many seconds of that clock (a fake clock just advances).
  std::function<void(double)> wait_s;
};

enum class GpsSourceKind {
  gpsd,      ///< a running gpsd (live)
  nmea_log,  ///< a recorded NMEA log, each epoch handed out when its time comes on the clock
};

/// The GPS (settings `gps.source`, `gps.host`, `gps.port`, `gps.nmea_log`).
struct GpsConfig {
  GpsSourceKind kind = GpsSourceKind::gpsd;
  std::string host = "localhost";  ///< gpsd
  int port = 2947;
  double reconnect_s = 1.0;        ///< gpsd: wait between connection attempts
  std::string nmea_log;            ///< nmea_log: the file (required)
  gps::NmeaParams nmea;            ///< nmea_log: how it is read (plausibility bounds)
};

/// Opens the source. gpsd connects on its first poll and never throws; an NMEA log is read and
/// parsed now and plays on `clock`. Throws GpsSourceError, one line: "gps.nmea_log: required with
/// gps.source: nmea_log", or the log's own error naming the file.
std::unique_ptr<GpsSource> openGpsSource(const GpsConfig& config, LogClock clock = {});

}  // namespace monoalt::gpsd
