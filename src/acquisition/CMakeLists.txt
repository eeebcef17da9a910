# gonio_acquisition: rig kinematics, scan plans, calibration, crash-safe sessions. It packs
# sessions into the store and fits as it plans adaptive scans, so it uses store and fit.
gonio_add_library(gonio_acquisition acquisition FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
