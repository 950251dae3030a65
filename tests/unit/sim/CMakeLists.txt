monoalt_test(test_sim SOURCES test_flight.cpp test_forward_camera.cpp LIBS monoalt::sim monoalt::gps LABELS unit)
