monoalt_test(test_ui SOURCES test_svg_plot.cpp test_html_report.cpp LIBS monoalt::ui LABELS unit)
