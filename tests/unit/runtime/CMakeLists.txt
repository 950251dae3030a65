monoalt_test(test_runtime SOURCES test_settings.cpp test_telemetry.cpp LIBS monoalt::runtime LABELS unit)
