# Driver tests. Every test_*.cpp goes into gonio_drivers_tests (in-process simulation, codecs);
# every test_umockdev_*.cpp goes, with the umockdev harness, into gonio_umockdev_tests, which
# runs the real libusb backend against simulated devices under umockdev's preload library. Both
# link the simulator (gonio_sim) and compile in the CLI's device commands (src/cli), which they
# drive over a simulated bus.
file(GLOB driver_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
file(GLOB umockdev_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_umockdev_*.cpp)
if(umockdev_test_sources)
  list(REMOVE_ITEM driver_test_sources ${umockdev_test_sources})
endif()

set(cli_device_commands ${PROJECT_SOURCE_DIR}/src/cli/device_commands.cpp
                        ${PROJECT_SOURCE_DIR}/src/cli/sensor_command.cpp)

if(driver_test_sources)
  gonio_add_test(gonio_drivers_tests SOURCES ${driver_test_sources} ${cli_device_commands}
                 LIBS gonio_sim gonio_store PkgConfig::LIBUSB)
  target_include_directories(gonio_drivers_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)
endif()

if(umockdev_test_sources)
  pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
  gonio_add_test(gonio_umockdev_tests
    SOURCES ${umockdev_test_sources} ${CMAKE_CURRENT_SOURCE_DIR}/umockdev_harness.cpp
            ${cli_device_commands}
    LIBS gonio_sim PkgConfig::UMOCKDEV)
  target_include_directories(gonio_umockdev_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/cli)
  # Without the preload library libusb sees no emulated devices.
  target_link_libraries(gonio_umockdev_tests PRIVATE
    -Wl,--push-state,--no-as-needed -lumockdev-preload -Wl,--pop-state)
  # test_umockdev_cli.cpp runs the gonio executable under the preload library.
  if(TARGET gonio)
    target_compile_definitions(gonio_umockdev_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
    add_dependencies(gonio_umockdev_tests gonio)
  endif()
endif()
