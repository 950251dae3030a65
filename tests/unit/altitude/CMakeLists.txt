monoalt_test(test_altitude SOURCES test_calibration_table.cpp test_filter.cpp test_estimator.cpp
  LIBS monoalt::altitude LABELS unit)
