// libgps client of a running gpsd: TPV reports turned into the GpsFix values the NMEA reader gives
// replay, the raw NMEA kept for recording (WATCH_NMEA), reconnection after a gpsd restart.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "monoalt/core/gps_fix.hpp"
#include "monoalt/gpsd/gps_source.hpp"

namespace monoalt::gpsd {

struct GpsdParams {
  std::string host = "localhost";
  int port = 2947;
  double reconnect_s = 1.0;  ///< wait between connection attempts
  /// The session's time (UTC s; empty: the system clock): a receiver that sends no date (GGA
  /// without RMC or ZDA) leaves gpsd's reports undated; they take the day that puts their GGA
  /// time of day nearest this, as replay dates such a log by the frames.
  std::function<double()> reference_utc_s;
};

/// gpsd's reports as a GpsSource: one TPV per sentence (see GpsPoll::fixes), connected after the
/// poll when the link to gpsd is up.
class GpsdClient final : public GpsSource {
public:
  explicit GpsdClient(GpsdParams params);
  ~GpsdClient() override;

  /// Connects if needed (at most every reconnect_s) and reads whatever arrives within
  /// `timeout_s`. Never throws for gpsd faults: they come back in GpsPoll::error.
  GpsPoll poll(double timeout_s) override;
  [[nodiscard]] bool connected() const override;
  [[nodiscard]] std::string describe() const override;  ///< "gpsd://host:port"

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Appends or replaces (same utc_s as the last) one fix update in an epoch history.
void mergeFix(std::vector<core::GpsFix>& history, const core::GpsFix& fix);

}  // namespace monoalt::gpsd
