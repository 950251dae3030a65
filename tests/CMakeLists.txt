# GoogleTest suite. Labels: unit, integration, slow.
include(GoogleTest)

# Test data: the repository's data/ (real photographs and NMEA logs, see data/SOURCES.md).
set(MONOALT_DATA_DIR ${PROJECT_SOURCE_DIR}/data)

# monoalt_test(NAME SOURCES ... LIBS ... LABELS ... [TIMEOUT SECONDS] [RUN_SERIAL])
# The ctest properties are set by an include file over the discovered tests, not through
# gtest_discover_tests' PROPERTIES: that flattens into one list, so two labels ("integration;slow")
# shifted every property after them (RUN_SERIAL and TIMEOUT were silently lost that way).
function(monoalt_test name)
  cmake_parse_arguments(T "RUN_SERIAL;ONE_PROCESS" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} monoalt_test_support GTest::gtest_main
    monoalt_warnings monoalt_sanitize)
  target_compile_definitions(${name} PRIVATE MONOALT_DATA_DIR="${MONOALT_DATA_DIR}"
    MONOALT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(T_ONE_PROCESS)
    # Tests that share an expensive fixture (SetUpTestSuite) run as one ctest entry, once.
    add_test(NAME ${name} COMMAND ${name})
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
    if(T_TIMEOUT)
      set_tests_properties(${name} PROPERTIES TIMEOUT ${T_TIMEOUT})
    endif()
    return()
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
  set(props "LABELS \"${T_LABELS}\"")
  if(T_TIMEOUT)
    string(APPEND props " TIMEOUT ${T_TIMEOUT}")
  endif()
  if(T_RUN_SERIAL)
    string(APPEND props " RUN_SERIAL TRUE")
  endif()
  set(file "${CMAKE_CURRENT_BINARY_DIR}/${name}_properties.cmake")
  file(WRITE "${file}" "foreach(t IN LISTS ${name}_TESTS)\n  set_tests_properties(\"\${t}\" PROPERTIES ${props})\nendforeach()\n")
  set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES "${file}")
endfunction()

add_subdirectory(support)
add_subdirectory(unit)
add_subdirectory(integration)
