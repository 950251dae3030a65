monoalt_module(gps SOURCES nmea_sentences.cpp nmea_epochs.cpp nmea_plausibility.cpp ground_speed.cpp fused_speed.cpp
  PUBLIC_DEPS monoalt::core PRIVATE_DEPS Eigen3::Eigen PkgConfig::GEOGRAPHICLIB)
