monoalt_test(test_gpsd SOURCES test_gpsd_client.cpp LIBS monoalt::gpsd monoalt::gps LABELS "unit;integration")
