add_executable(monoalt main.cpp console_log.cpp cmd_simulate.cpp cmd_replay.cpp cmd_run.cpp cmd_ctl.cpp cmd_import.cpp cmd_calibrate.cpp)
target_include_directories(monoalt PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(monoalt PRIVATE monoalt::runtime monoalt::ui monoalt::sim monoalt::calib CLI11::CLI11 spdlog::spdlog
  monoalt_warnings monoalt_sanitize)
set_target_properties(monoalt PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
# simulate and the operator window load it at run time (ui/cv_gui.hpp): build it with the binary.
add_dependencies(monoalt monoalt_cvgui)
