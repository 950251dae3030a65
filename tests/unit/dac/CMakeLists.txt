monoalt_test(test_dac SOURCES test_dac.cpp LIBS monoalt::dac LABELS unit)
