monoalt_test(test_session SOURCES test_forward_pipeline.cpp test_flight_session.cpp test_autopilot_attitude.cpp
  LIBS monoalt::session monoalt::sim opencv_imgcodecs LABELS unit)
