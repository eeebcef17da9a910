# gonio_drivers: USB transport (libusb), FTDI + Thorlabs APT motion, USBTMC + SCPI radiometer.
# gonio_sim: the simulated devices that speak the same protocols (drivers/sim), a layer of its own
# on top of the drivers; gonio_drivers never depends on it.
gonio_add_library(gonio_drivers drivers FOLDER ${CMAKE_CURRENT_SOURCE_DIR} EXCLUDE sim)
target_link_libraries(gonio_drivers PRIVATE PkgConfig::LIBUSB PUBLIC Threads::Threads)
