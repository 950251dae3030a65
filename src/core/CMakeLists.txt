monoalt_module(core SOURCES units.cpp PUBLIC_DEPS monoalt_opencv_core)
