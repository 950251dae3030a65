monoalt_test(test_runtime SOURCES test_settings.cpp test_config_files.cpp test_text_file.cpp test_telemetry.cpp
  test_recorder.cpp test_control_socket.cpp test_time_overlap.cpp test_live_fix_screen.cpp test_mavlink_link.cpp test_replay_report.cpp
  LIBS monoalt::runtime monoalt::sim opencv_imgcodecs LABELS unit)
# test_config_files reads the shipped configs.
target_compile_definitions(test_runtime PRIVATE MONOALT_CONFIG_DIR="${PROJECT_SOURCE_DIR}/config")
