monoalt_test(test_mavlink SOURCES test_mavlink.cpp test_boot_clock.cpp LIBS monoalt::mavlink LABELS unit)
