monoalt_module(sim SOURCES flight.cpp
  PUBLIC_DEPS monoalt::core monoalt_opencv_core
  PRIVATE_DEPS PkgConfig::GEOGRAPHICLIB)
