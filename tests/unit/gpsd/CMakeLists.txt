# gpsd client against gpsfake: bounded by a ctest timeout.
monoalt_test(test_gpsd SOURCES test_gpsd_client.cpp LIBS monoalt::gpsd monoalt::gps LABELS "unit;integration" TIMEOUT 120)
monoalt_test(test_nmea_log_source SOURCES test_nmea_log_source.cpp LIBS monoalt::gpsd monoalt::gps LABELS unit)
