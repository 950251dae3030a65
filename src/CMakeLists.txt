# One library per module. Pure core: core, vision, gps, altitude, control, sim (OpenCV
# core/imgproc, Eigen, GeographicLib only), session (their wiring). Edges and wiring: runtime, cli.
add_subdirectory(core)
add_subdirectory(vision)
add_subdirectory(gps)
add_subdirectory(altitude)
add_subdirectory(control)
add_subdirectory(mavlink)
add_subdirectory(sim)
add_subdirectory(session)
# Camera calibration (monoalt calibrate): no I/O, but OpenCV's calib3d, kept out of the core.
add_subdirectory(calib)
add_subdirectory(capture)
add_subdirectory(dac)
add_subdirectory(gpsd)
add_subdirectory(ui)
add_subdirectory(runtime)
add_subdirectory(cli)
