monoalt_module(sim SOURCES attitude.cpp flight.cpp forward_camera.cpp
  PUBLIC_DEPS monoalt::core monoalt_opencv_core
  PRIVATE_DEPS monoalt::vision PkgConfig::GEOGRAPHICLIB)
