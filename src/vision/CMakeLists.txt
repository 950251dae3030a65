monoalt_module(vision SOURCES field.cpp feature_blocks.cpp block_matcher.cpp subpixel.cpp trust.cpp
  direction.cpp motion_field.cpp skyline.cpp
  PUBLIC_DEPS monoalt::core monoalt_opencv_core)
