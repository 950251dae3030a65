monoalt_module(gpsd SOURCES gpsd_client.cpp PUBLIC_DEPS monoalt::core PRIVATE_DEPS PkgConfig::LIBGPS)
