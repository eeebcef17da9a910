# gonio_drivers: USB transport (libusb), FTDI + Thorlabs APT motion, USBTMC + SCPI radiometer,
# and the simulated devices that speak the same protocols.
gonio_add_library(gonio_drivers drivers FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_drivers PRIVATE PkgConfig::LIBUSB PUBLIC Threads::Threads)
