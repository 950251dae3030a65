monoalt_test(test_gps SOURCES test_nmea.cpp test_ground_speed.cpp LIBS monoalt::gps monoalt::sim LABELS unit)
