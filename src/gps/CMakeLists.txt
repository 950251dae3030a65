monoalt_module(gps SOURCES nmea.cpp ground_speed.cpp
  PUBLIC_DEPS monoalt::core PRIVATE_DEPS Eigen3::Eigen PkgConfig::GEOGRAPHICLIB)
