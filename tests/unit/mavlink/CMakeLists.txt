monoalt_test(test_mavlink SOURCES test_mavlink.cpp LIBS monoalt::mavlink LABELS unit)
