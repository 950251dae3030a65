monoalt_test(test_capture SOURCES test_capture.cpp LIBS monoalt::capture LABELS unit)
