monoalt_module(ui SOURCES plot.cpp svg_plot.cpp html_report.cpp overlay.cpp operator_view.cpp cv_gui_loader.cpp display.cpp
  PUBLIC_DEPS monoalt_opencv_core monoalt::vision PRIVATE_DEPS monoalt::capture opencv_imgproc ${CMAKE_DL_LIBS})

# OpenCV's imgcodecs and highgui live only in this module, loaded with dlopen when used (simulate's
# photographs, the operator window); see include/monoalt/ui/cv_gui.hpp. Built beside the binary.
add_library(monoalt_cvgui MODULE cv_gui_module.cpp)
target_include_directories(monoalt_cvgui PRIVATE ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(monoalt_cvgui PRIVATE monoalt_opencv_core opencv_imgcodecs opencv_highgui monoalt_warnings
  monoalt_sanitize)
set_target_properties(monoalt_cvgui PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}
  CXX_VISIBILITY_PRESET hidden)
