// libgps client of a running gpsd: TPV reports turned into the GpsFix values the NMEA reader gives
// replay, the raw NMEA kept for recording (WATCH_NMEA), reconnection after a gpsd restart.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "monoalt/core/gps_fix.hpp"

namespace monoalt::gpsd {

struct GpsdParams {
  std::string host = "localhost";
  int port = 2947;
  double reconnect_s = 1.0;  ///< wait between connection attempts
};

/// What one poll brought.
struct GpsdPoll {
  /// Fix updates, in arrival order. gpsd sends a TPV per sentence, so one epoch (one utc_s)
  /// arrives several times, each time more complete: a fix with the same utc_s as the previous
  /// one replaces it. The last TPV of an epoch carries what the NMEA reader makes of it.
  std::vector<core::GpsFix> fixes;
  std::vector<std::string> nmea;  ///< raw sentences as received, without line ending
  bool connected = false;         ///< connected to gpsd after this poll
  std::string error;              ///< a connection problem in this poll (one line, names host:port)
};

class GpsdClient {
public:
  explicit GpsdClient(GpsdParams params);
  ~GpsdClient();
  GpsdClient(const GpsdClient&) = delete;
  GpsdClient& operator=(const GpsdClient&) = delete;

  /// Connects if needed (at most every reconnect_s) and reads whatever arrives within
  /// `timeout_s`. Never throws for gpsd faults: they come back in GpsdPoll::error.
  GpsdPoll poll(double timeout_s);
  [[nodiscard]] bool connected() const;
  [[nodiscard]] std::string describe() const;  ///< "gpsd://host:port"

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Appends or replaces (same utc_s as the last) one fix update in an epoch history.
void mergeFix(std::vector<core::GpsFix>& history, const core::GpsFix& fix);

}  // namespace monoalt::gpsd
