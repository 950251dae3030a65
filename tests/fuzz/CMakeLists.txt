# libFuzzer targets (clang, MONOALT_FUZZ=ON): every parser of outside input, each fed the bytes
# of one file. Built in an ASan+UBSan tree (scripts/sanitize.sh, scripts/fuzz.sh); a crash, a
# leak, undefined behaviour, an exception outside the parser's documented one or a hang fails.
#
# The modules under test get coverage instrumentation (fuzzer-no-link) so libFuzzer can steer by
# it; the others stay as they are, so the unit tests of the same tree do not pay for it.
foreach(module gps altitude capture runtime mavlink)
  target_compile_options(monoalt_${module} PRIVATE -fsanitize=fuzzer-no-link)
endforeach()

# monoalt_fuzzer(NAME LIBS...): tests/fuzz/NAME.cpp, a libFuzzer main, its seed corpus in
# corpus/NAME and the inputs that once failed in regressions/NAME. The ctest "fuzz.NAME" (label
# fuzz) runs it once on each of those files: every case found stays fixed.
function(monoalt_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${ARGN} monoalt_warnings monoalt_sanitize)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  set_property(GLOBAL APPEND PROPERTY MONOALT_FUZZERS ${name})
  file(GLOB cases CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name}/*
    ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name}/*)
  add_test(NAME fuzz.${name} COMMAND ${name} -timeout=5 -rss_limit_mb=2048 ${cases})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

monoalt_fuzzer(fuzz_nmea monoalt::gps)
monoalt_fuzzer(fuzz_settings monoalt::runtime)
monoalt_fuzzer(fuzz_frames_csv monoalt::capture)
monoalt_fuzzer(fuzz_calibration_csv monoalt::altitude)
monoalt_fuzzer(fuzz_truth_csv monoalt::runtime)
monoalt_fuzzer(fuzz_control_request monoalt::runtime)
monoalt_fuzzer(fuzz_mavlink monoalt::mavlink)

get_property(fuzzers GLOBAL PROPERTY MONOALT_FUZZERS)
add_custom_target(fuzzers DEPENDS ${fuzzers})
