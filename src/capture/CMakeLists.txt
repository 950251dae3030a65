monoalt_module(capture SOURCES file_source.cpp PUBLIC_DEPS monoalt::core PRIVATE_DEPS opencv_videoio)
