monoalt_module(vision SOURCES field.cpp feature_blocks.cpp feature_kernels.cpp block_matcher.cpp sad_kernels.cpp subpixel.cpp trust.cpp
  sad_band_search.cpp sad_depth_search.cpp
  direction.cpp lens.cpp motion_field.cpp smoothing.cpp lk_kernels.cpp skyline.cpp skyline_kernels.cpp skyline_grid.cpp
  skyline_hough.cpp skyline_sides.cpp skyline_edges.cpp skyline_fit.cpp skyline_score.cpp attitude.cpp visual_gyro.cpp gyro_kernels.cpp
  PUBLIC_DEPS monoalt::core monoalt_opencv_core
  PRIVATE_DEPS hwy::hwy)
# The *_kernels.cpp and sad_*_search.cpp files and smoothing.cpp re-include themselves once per SIMD target (Highway foreach_target).
target_include_directories(monoalt_vision PRIVATE ${PROJECT_SOURCE_DIR}/src)
