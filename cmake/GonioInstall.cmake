# Install rules and the Debian package: the gonio CLI, the layers' libraries and public headers, a
# CMake package (gonioConfig.cmake: imported targets gonio::gonio and gonio::<layer>), gonio.pc,
# the udev rules, and (python/CMakeLists.txt) the Python package. docs/library.md says what is
# public. Included from the top-level CMakeLists.txt once every layer and the CLI exist.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# The CMake package and the pkg-config file go below the multiarch library folder.
set(GONIO_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/gonio)

# gonio_core ... gonio_output as gonio::core ... gonio::output; gonio_all as gonio::gonio.
set(gonio_installed_layers)
foreach(layer IN LISTS GONIO_LAYERS)
  set_target_properties(gonio_${layer} PROPERTIES EXPORT_NAME ${layer})
  list(APPEND gonio_installed_layers gonio_${layer})
endforeach()
set_target_properties(gonio_all PROPERTIES EXPORT_NAME gonio)

install(TARGETS ${gonio_installed_layers} gonio_all
        EXPORT gonioTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS gonio RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)

# Public headers: include/gonio/<layer>/ of every layer, as the build's layer folders show them
# (the internal headers live beside the sources in src/ and are not installed).
foreach(layer IN LISTS GONIO_LAYERS)
  if(EXISTS ${PROJECT_SOURCE_DIR}/include/gonio/${layer})
    install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/gonio/${layer}
            DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gonio COMPONENT dev
            FILES_MATCHING PATTERN "*.hpp")
  endif()
endforeach()

install(EXPORT gonioTargets NAMESPACE gonio:: DESTINATION ${GONIO_INSTALL_CMAKEDIR} COMPONENT dev)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/gonioConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/gonioConfig.cmake
                              INSTALL_DESTINATION ${GONIO_INSTALL_CMAKEDIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/gonioConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/gonioConfig.cmake ${PROJECT_BINARY_DIR}/gonioConfigVersion.cmake
        DESTINATION ${GONIO_INSTALL_CMAKEDIR} COMPONENT dev)

# pkg-config: the static libraries in link order, then what they use.
file(RELATIVE_PATH GONIO_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
configure_file(${PROJECT_SOURCE_DIR}/cmake/gonio.pc.in ${PROJECT_BINARY_DIR}/gonio.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/gonio.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
        COMPONENT dev)

# The udev rules that give the users of the plugdev group the devices (udev/70-gonio.rules).
install(FILES ${PROJECT_SOURCE_DIR}/udev/70-gonio.rules DESTINATION lib/udev/rules.d
        COMPONENT runtime)

# cpack -G DEB: one package of everything above. dpkg-shlibdeps finds the shared libraries the CLI
# and the Python module load; the rest is what the Python package imports and what
# the CMake package finds again (find_dependency in gonioConfig.cmake).
set(CPACK_PACKAGE_NAME gonio)
set(CPACK_PACKAGE_VENDOR "gonio")
set(CPACK_PACKAGE_CONTACT "gonio maintainers <gonio@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# The extension is built for one python3 version (python/CMakeLists.txt; Debian 12: 3.11).
if(GONIO_PYTHON_VERSION_MINOR)
  math(EXPR gonio_next_minor "${GONIO_PYTHON_VERSION_MINOR} + 1")
  set(CPACK_DEBIAN_PACKAGE_DEPENDS
      "python3 (>= 3.${GONIO_PYTHON_VERSION_MINOR}), python3 (<< 3.${gonio_next_minor}), python3-numpy")
endif()
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS
    "libeigen3-dev, nlohmann-json3-dev, libceres-dev, libopenexr-dev, libusb-1.0-0-dev, zlib1g-dev, pkg-config")
include(CPack)
