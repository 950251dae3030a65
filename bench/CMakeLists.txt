# Google Benchmark programs; scripts/bench.sh builds and runs them all and prints one table.
add_executable(bench_downward bench_downward.cpp)
target_link_libraries(bench_downward PRIVATE monoalt::vision monoalt::altitude benchmark::benchmark hwy::hwy
  opencv_imgcodecs opencv_video monoalt_warnings)
target_compile_definitions(bench_downward PRIVATE MONOALT_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(bench_skyline bench_skyline.cpp)
target_link_libraries(bench_skyline PRIVATE monoalt::vision benchmark::benchmark opencv_imgcodecs monoalt_warnings)
target_compile_definitions(bench_skyline PRIVATE MONOALT_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(bench_stages bench_stages.cpp)
target_link_libraries(bench_stages PRIVATE monoalt::vision monoalt::altitude benchmark::benchmark opencv_imgcodecs
  monoalt_warnings)
target_compile_definitions(bench_stages PRIVATE MONOALT_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

# The forward test corpus of issue 13 (tests/support/forward_corpus.cpp, compiled in so that the
# benchmark builds without the test suite): time per frame beside availability and false lines.
add_executable(bench_skyline_corpus bench_skyline_corpus.cpp ${PROJECT_SOURCE_DIR}/tests/support/forward_corpus.cpp)
target_include_directories(bench_skyline_corpus PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(bench_skyline_corpus PRIVATE monoalt::session monoalt::sim benchmark::benchmark opencv_imgcodecs
  monoalt_warnings)
target_compile_definitions(bench_skyline_corpus PRIVATE MONOALT_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(bench_gyro bench_gyro.cpp)
target_link_libraries(bench_gyro PRIVATE monoalt::vision monoalt::sim benchmark::benchmark opencv_imgcodecs
  opencv_video monoalt_warnings)
target_include_directories(bench_gyro PRIVATE ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(bench_gyro PRIVATE MONOALT_DATA_DIR="${PROJECT_SOURCE_DIR}/data")

add_executable(bench_gps bench_gps.cpp)
target_link_libraries(bench_gps PRIVATE monoalt::gps benchmark::benchmark monoalt_warnings)
