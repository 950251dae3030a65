# Warning and sanitizer flags, applied per target through monoalt_target_defaults().
add_library(monoalt_warnings INTERFACE)
target_compile_options(monoalt_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  -Wno-sign-conversion $<$<BOOL:${MONOALT_WERROR}>:-Werror>)

add_library(monoalt_sanitize INTERFACE)
if(MONOALT_SANITIZE)
  target_compile_options(monoalt_sanitize INTERFACE -fsanitize=${MONOALT_SANITIZE} -fno-omit-frame-pointer)
  target_link_options(monoalt_sanitize INTERFACE -fsanitize=${MONOALT_SANITIZE})
  # UBSan reports and carries on by default: a test would pass with undefined behaviour in it.
  if(MONOALT_SANITIZE MATCHES "undefined")
    target_compile_options(monoalt_sanitize INTERFACE -fno-sanitize-recover=undefined)
    target_link_options(monoalt_sanitize INTERFACE -fno-sanitize-recover=undefined)
  endif()
endif()

# monoalt_module(NAME SOURCES... [PUBLIC_DEPS ...] [PRIVATE_DEPS ...])
# One library per module, alias monoalt::NAME, public headers under include/monoalt/.
function(monoalt_module name)
  cmake_parse_arguments(M "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(monoalt_${name} STATIC ${M_SOURCES})
  add_library(monoalt::${name} ALIAS monoalt_${name})
  target_include_directories(monoalt_${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(monoalt_${name} PUBLIC ${M_PUBLIC_DEPS} PRIVATE ${M_PRIVATE_DEPS}
    monoalt_warnings monoalt_sanitize)
endfunction()
