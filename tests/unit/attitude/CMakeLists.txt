# Attitude compensation of the downward motion (issue 6), checked against the simulator's geometry.
monoalt_test(test_attitude SOURCES test_attitude.cpp LIBS monoalt::vision monoalt::altitude monoalt::sim
  opencv_imgcodecs LABELS unit)
