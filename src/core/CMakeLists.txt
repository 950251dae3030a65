monoalt_module(core SOURCES units.cpp time.cpp PUBLIC_DEPS monoalt_opencv_core)
