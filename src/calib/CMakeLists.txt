monoalt_module(calib SOURCES chessboard.cpp distance_table.cpp PUBLIC_DEPS monoalt_opencv_core monoalt::vision monoalt::altitude
  PRIVATE_DEPS opencv_calib3d opencv_aruco)
