# Integration tests run the real monoalt executable (simulate, then replay).
monoalt_test(test_end_to_end SOURCES test_end_to_end.cpp LIBS monoalt::altitude monoalt::control LABELS "integration;slow")
monoalt_test(test_bad_input SOURCES test_bad_input.cpp LIBS LABELS integration)
add_dependencies(test_end_to_end monoalt)
add_dependencies(test_bad_input monoalt)
monoalt_test(test_forward_stream SOURCES test_forward_stream.cpp LIBS monoalt::control opencv_videoio LABELS "integration;slow")
add_dependencies(test_forward_stream monoalt)
monoalt_test(test_attitude_flights SOURCES test_attitude_flights.cpp LIBS LABELS "integration;slow")
add_dependencies(test_attitude_flights monoalt)
# The daemon against a real gpsd (gpsfake): each test bounded by a ctest timeout, never a hang.
# RUN_SERIAL: gpsfake paces the log in real time; a second test beside it on a 2-core machine
# makes it fall behind the video (no fix after t: no altitude), which is right but not the test.
# Four programs by theme, suite Daemon in each (scripts/sanitize.sh builds them for its tsan stage).
add_library(monoalt_daemon_test_support STATIC daemon_test_support.cpp)
target_link_libraries(monoalt_daemon_test_support PUBLIC monoalt_test_support PRIVATE monoalt_warnings monoalt_sanitize)
foreach(name IN ITEMS test_daemon_control test_daemon_faults test_daemon_gpsd test_daemon_gps_time)
  monoalt_test(${name} SOURCES ${name}.cpp LIBS monoalt_daemon_test_support monoalt::control LABELS "integration;slow"
    TIMEOUT 180 RUN_SERIAL)
  add_dependencies(${name} monoalt)
endforeach()
# GPS input that cannot fool replay (issue 14): absurd speeds, date-less logs, logs off the video.
monoalt_test(test_gps_input SOURCES test_gps_input.cpp LIBS monoalt::gps LABELS integration)
add_dependencies(test_gps_input monoalt)
# monoalt import (issue 16): capture-card recordings made with ffmpeg from simulated flights.
monoalt_test(test_import SOURCES test_import.cpp LIBS LABELS integration)
add_dependencies(test_import monoalt)
# The daemon's MAVLink output received on a loopback UDP socket (issue 16).
monoalt_test(test_mavlink_daemon SOURCES test_mavlink_daemon.cpp LIBS monoalt::mavlink LABELS "integration;slow" TIMEOUT 120)
add_dependencies(test_mavlink_daemon monoalt)
# monoalt calibrate on chessboard videos rendered through a known lens (issue 16).
monoalt_test(test_calibrate SOURCES test_calibrate.cpp LIBS monoalt::runtime monoalt::capture monoalt::sim monoalt::altitude opencv_calib3d opencv_aruco
  LABELS "integration;slow" ONE_PROCESS TIMEOUT 300)
add_dependencies(test_calibrate monoalt)
# report.html loaded by headless Chromium (issue 16): no console error, plots, tables, stills.
monoalt_test(test_report SOURCES test_report.cpp LIBS opencv_imgcodecs LABELS "integration;slow" TIMEOUT 240)
add_dependencies(test_report monoalt)
# down.attitude_compensation: mavlink: the daemon with a UDP peer in the autopilot's place (issue 16).
monoalt_test(test_mavlink_attitude SOURCES test_mavlink_attitude.cpp LIBS monoalt::mavlink monoalt::sim monoalt::runtime
  LABELS "integration;slow" TIMEOUT 240)
add_dependencies(test_mavlink_attitude monoalt)
