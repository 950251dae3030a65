monoalt_test(test_sim SOURCES test_flight.cpp LIBS monoalt::sim monoalt::gps LABELS unit)
