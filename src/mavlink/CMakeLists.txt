# Pure: MAVLink v2 message encoding and decoding (no sockets; the UDP link is in runtime).
monoalt_module(mavlink SOURCES messages.cpp boot_clock.cpp)
