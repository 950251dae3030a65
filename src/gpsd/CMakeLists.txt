monoalt_module(gpsd SOURCES gpsd_client.cpp nmea_log_source.cpp gps_source.cpp
  PUBLIC_DEPS monoalt::core monoalt::gps PRIVATE_DEPS PkgConfig::LIBGPS)
