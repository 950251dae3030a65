add_library(monoalt_test_support STATIC test_data.cpp process.cpp child_process.cpp)
target_include_directories(monoalt_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(monoalt_test_support PUBLIC monoalt_opencv_core opencv_imgcodecs GTest::gtest
  PRIVATE monoalt_warnings)
target_compile_definitions(monoalt_test_support PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}"
  MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")
