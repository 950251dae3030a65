monoalt_module(vision SOURCES field.cpp feature_blocks.cpp block_matcher.cpp sad_kernels.cpp subpixel.cpp trust.cpp
  direction.cpp motion_field.cpp skyline.cpp attitude.cpp
  PUBLIC_DEPS monoalt::core monoalt_opencv_core
  PRIVATE_DEPS hwy::hwy)
# sad_kernels.cpp re-includes itself once per SIMD target (Highway foreach_target).
target_include_directories(monoalt_vision PRIVATE ${PROJECT_SOURCE_DIR}/src)
