# gonio_drivers: USB transport (libusb), FTDI + Thorlabs APT motion, USBTMC + SCPI radiometer,
# and the simulated devices that speak the same protocols.
gonio_add_library(gonio_drivers ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_drivers PUBLIC gonio_core PkgConfig::LIBUSB Threads::Threads)
