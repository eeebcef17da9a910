# gonio_sim: simulated APT controllers, PM100 meters, their optical bench and faults, an
# in-process USB bus and a virtual clock, for `gonio acquire --device sim`, tests and benchmarks.
gonio_add_library(gonio_sim sim FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
