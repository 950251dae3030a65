monoalt_module(ui SOURCES plot.cpp overlay.cpp operator_view.cpp PUBLIC_DEPS monoalt_opencv_core monoalt::vision
  PRIVATE_DEPS opencv_imgcodecs opencv_imgproc opencv_highgui)
