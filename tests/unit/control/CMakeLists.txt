monoalt_test(test_control SOURCES test_laws.cpp test_supervisor.cpp LIBS monoalt::control LABELS unit)
