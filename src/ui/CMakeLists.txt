monoalt_module(ui SOURCES plot.cpp PUBLIC_DEPS monoalt_opencv_core PRIVATE_DEPS opencv_imgcodecs)
