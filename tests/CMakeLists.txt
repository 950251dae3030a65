# GoogleTest suite. Labels: unit, integration, slow.
include(GoogleTest)

# Test data: the repository's data/ (real photographs and NMEA logs, see data/SOURCES.md).
set(MONOALT_DATA_DIR ${PROJECT_SOURCE_DIR}/data)

# monoalt_test(NAME SOURCES ... LIBS ... LABELS ...)
function(monoalt_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} monoalt_test_support GTest::gtest_main
    monoalt_warnings monoalt_sanitize)
  target_compile_definitions(${name} PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}"
    MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS "${T_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

add_subdirectory(support)
add_subdirectory(unit)
add_subdirectory(integration)
