# Downward vision stage (SPEC sections 2 and 3): real aerial photos moved by known shifts.
monoalt_test(test_vision
  SOURCES test_field.cpp test_feature_blocks.cpp test_block_matcher.cpp test_subpixel.cpp test_trust.cpp
          test_direction.cpp test_motion_field.cpp test_disparity.cpp test_lens.cpp
  LIBS monoalt::vision monoalt::altitude opencv_calib3d LABELS unit)
monoalt_test(test_block_matcher_targets SOURCES test_block_matcher_targets.cpp LIBS monoalt::vision hwy::hwy LABELS unit)
monoalt_test(test_vision_targets SOURCES test_vision_targets.cpp LIBS monoalt::vision hwy::hwy LABELS unit)
monoalt_test(test_smoothing SOURCES test_smoothing.cpp LIBS monoalt::vision hwy::hwy LABELS unit)
# It replaces the C allocator, which sanitizers replace too.
if(NOT MONOALT_SANITIZE)
  monoalt_test(test_allocations SOURCES test_allocations.cpp LIBS monoalt::vision monoalt::altitude LABELS unit)
endif()
