# gonio_acquisition: rig kinematics, scan plans, calibration, crash-safe sessions.
gonio_add_library(gonio_acquisition ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_acquisition PUBLIC gonio_core gonio_drivers gonio_store gonio_fit)
