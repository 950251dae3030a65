// The GPS factory: a GpsConfig to its backend (gpsd client, NMEA log playback).
#include "monoalt/gpsd/gps_source.hpp"

#include "monoalt/gpsd/gpsd_client.hpp"
#include "monoalt/gpsd/nmea_log_source.hpp"

namespace monoalt::gpsd {

std::unique_ptr<GpsSource> openGpsSource(const GpsConfig& config, LogClock clock) {
  switch (config.kind) {
    case GpsSourceKind::nmea_log:
      if (config.nmea_log.empty()) throw GpsSourceError("gps.nmea_log: required with gps.source: nmea_log");
      return NmeaLogSource::open(config.nmea_log, std::move(clock), config.nmea);
    case GpsSourceKind::gpsd: break;
  }
  return std::make_unique<GpsdClient>(GpsdParams{config.host, config.port, config.reconnect_s, std::move(clock.now_utc_s)});
}

}  // namespace monoalt::gpsd
