monoalt_test(test_runtime SOURCES test_settings.cpp test_text_file.cpp test_telemetry.cpp test_recorder.cpp
  LIBS monoalt::runtime monoalt::sim opencv_imgcodecs LABELS unit)
