monoalt_module(runtime SOURCES settings.cpp telemetry.cpp truth.cpp downward_pipeline.cpp forward_pipeline.cpp replay.cpp
  bundle_writer.cpp
  PUBLIC_DEPS monoalt::vision monoalt::altitude monoalt::gps monoalt::control
  PRIVATE_DEPS monoalt::capture monoalt::ui monoalt::sim yaml-cpp opencv_videoio)
