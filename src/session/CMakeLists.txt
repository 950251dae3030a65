# The flight session: both pipelines, attitude history, GPS speed and supervisor; pure (no
# yaml-cpp, spdlog, FFmpeg, threads or clocks), driven alike by replay and the daemon.
monoalt_module(session SOURCES settings.cpp autopilot_attitude.cpp downward_pipeline.cpp forward_pipeline.cpp flight_session.cpp
  PUBLIC_DEPS monoalt::vision monoalt::altitude monoalt::gps monoalt::control)
