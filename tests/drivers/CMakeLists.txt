# Driver tests. Every test_*.cpp goes into gonio_drivers_tests (in-process simulation, codecs);
# every test_umockdev_*.cpp goes, with the umockdev harness, into gonio_umockdev_tests, which
# runs the real libusb backend against simulated devices under umockdev's preload library.
file(GLOB driver_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
file(GLOB umockdev_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_umockdev_*.cpp)
if(umockdev_test_sources)
  list(REMOVE_ITEM driver_test_sources ${umockdev_test_sources})
endif()

if(driver_test_sources)
  gonio_add_test(gonio_drivers_tests SOURCES ${driver_test_sources} LIBS gonio_drivers gonio_store PkgConfig::LIBUSB)
endif()

if(umockdev_test_sources)
  pkg_check_modules(UMOCKDEV REQUIRED IMPORTED_TARGET umockdev-1.0)
  gonio_add_test(gonio_umockdev_tests
    SOURCES ${umockdev_test_sources} ${CMAKE_CURRENT_SOURCE_DIR}/umockdev_harness.cpp
    LIBS gonio_drivers PkgConfig::UMOCKDEV)
  # Without the preload library libusb sees no emulated devices.
  target_link_libraries(gonio_umockdev_tests PRIVATE
    -Wl,--push-state,--no-as-needed -lumockdev-preload -Wl,--pop-state)
  # test_umockdev_cli.cpp runs the gonio executable under the preload library.
  if(TARGET gonio)
    target_compile_definitions(gonio_umockdev_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
    add_dependencies(gonio_umockdev_tests gonio)
  endif()
endif()
