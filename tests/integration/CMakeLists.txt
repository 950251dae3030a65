# Integration tests run the real monoalt executable (simulate, then replay).
monoalt_test(test_end_to_end SOURCES test_end_to_end.cpp LIBS monoalt::altitude monoalt::control LABELS "integration;slow")
monoalt_test(test_bad_input SOURCES test_bad_input.cpp LIBS LABELS integration)
add_dependencies(test_end_to_end monoalt)
add_dependencies(test_bad_input monoalt)
# The daemon against a real gpsd (gpsfake): each test bounded by a ctest timeout, never a hang.
add_executable(test_daemon test_daemon.cpp)
target_link_libraries(test_daemon PRIVATE monoalt_test_support GTest::gtest_main monoalt_warnings monoalt_sanitize)
target_compile_definitions(test_daemon PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}" MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")
gtest_discover_tests(test_daemon PROPERTIES LABELS "integration;slow" TIMEOUT 180 DISCOVERY_TIMEOUT 60)
add_dependencies(test_daemon monoalt)
