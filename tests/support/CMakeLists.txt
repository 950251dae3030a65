add_library(monoalt_test_support STATIC test_data.cpp process.cpp child_process.cpp)
target_include_directories(monoalt_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(monoalt_test_support PUBLIC monoalt_opencv_core opencv_imgcodecs GTest::gtest
  PRIVATE monoalt_warnings)
target_compile_definitions(monoalt_test_support PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}"
  MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")

# The forward test corpus of issue 13: scenes rendered by the project's forward camera simulator,
# run through the raw skyline detector and the ForwardPipeline, scored against their truth.
add_library(monoalt_forward_corpus STATIC forward_corpus.cpp)
target_include_directories(monoalt_forward_corpus PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(monoalt_forward_corpus PUBLIC monoalt::session monoalt::sim opencv_imgcodecs
  PRIVATE monoalt_warnings)
target_compile_definitions(monoalt_forward_corpus PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}")
