monoalt_module(runtime SOURCES settings.cpp text_file.cpp telemetry.cpp truth.cpp replay.cpp replay_report.cpp
  bundle_writer.cpp daemon.cpp daemon_capture.cpp daemon_dac.cpp daemon_gps.cpp daemon_status.cpp control_request.cpp control_socket.cpp recorder.cpp time_overlap.cpp importer.cpp mavlink_link.cpp live_fix_screen.cpp
  PUBLIC_DEPS monoalt::session monoalt::vision monoalt::altitude monoalt::gps monoalt::control monoalt::capture
  monoalt::dac monoalt::gpsd monoalt::mavlink PRIVATE_DEPS monoalt::ui monoalt::sim yaml-cpp spdlog::spdlog)
