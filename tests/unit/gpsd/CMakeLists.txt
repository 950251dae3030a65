# gpsd client against gpsfake: bounded by a ctest timeout.
add_executable(test_gpsd test_gpsd_client.cpp)
target_link_libraries(test_gpsd PRIVATE monoalt::gpsd monoalt::gps monoalt_test_support GTest::gtest_main
  monoalt_warnings monoalt_sanitize)
target_compile_definitions(test_gpsd PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}" MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(test_gpsd PROPERTIES LABELS "unit;integration" TIMEOUT 120 DISCOVERY_TIMEOUT 60)
