monoalt_module(altitude SOURCES calibration_table.cpp filter.cpp disparity.cpp estimator.cpp
  PUBLIC_DEPS monoalt::core monoalt::vision monoalt::gps PRIVATE_DEPS Eigen3::Eigen)
