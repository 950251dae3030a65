# One library per module. Pure core: core, vision, gps, altitude, control, sim (OpenCV
# core/imgproc, Eigen, GeographicLib only). Edges and wiring: runtime, cli.
add_subdirectory(core)
add_subdirectory(vision)
add_subdirectory(gps)
add_subdirectory(altitude)
add_subdirectory(control)
add_subdirectory(sim)
add_subdirectory(capture)
add_subdirectory(dac)
add_subdirectory(gpsd)
add_subdirectory(ui)
add_subdirectory(runtime)
add_subdirectory(cli)
