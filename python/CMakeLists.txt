# The Python module gonio (pybind11): python/src/*.cpp build the extension gonio._gonio, which
# python/gonio/__init__.py re-exports with the type stubs beside it. The build tree holds the
# package in build/<preset>/python/gonio (PYTHONPATH=build/<preset>/python imports it); the
# install puts it in PREFIX/lib/python3/dist-packages/gonio.
# Debian's python3 (pyenv or other interpreters earlier on PATH would not have python3-numpy).
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 2.10 CONFIG REQUIRED)
# For the Debian package's python3 dependency (cmake/GonioInstall.cmake).
set(GONIO_PYTHON_VERSION_MINOR ${Python_VERSION_MINOR} PARENT_SCOPE)
set(GONIO_PYTHON_EXECUTABLE ${Python_EXECUTABLE} PARENT_SCOPE)

# Debian's layout for Python modules that work with every Python 3 version it ships.
set(GONIO_INSTALL_PYTHONDIR lib/python3/dist-packages CACHE STRING
    "Where the gonio Python package is installed, relative to the prefix")
set(GONIO_PYTHON_PACKAGE_DIR ${PROJECT_BINARY_DIR}/python/gonio)
file(GLOB gonio_python_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(gonio_python MODULE NO_EXTRAS ${gonio_python_sources})
target_link_libraries(gonio_python PRIVATE gonio_core gonio_drivers gonio_sim gonio_store gonio_fit
                                           gonio_acquisition gonio_output)
set_target_properties(gonio_python PROPERTIES OUTPUT_NAME _gonio LIBRARY_OUTPUT_DIRECTORY
                                              ${GONIO_PYTHON_PACKAGE_DIR})
gonio_set_warnings(gonio_python)

# The pure-Python part and the stubs, copied beside the extension at build time.
set(gonio_python_files __init__.py __init__.pyi _gonio.pyi py.typed)
set(copied)
foreach(f IN LISTS gonio_python_files)
  add_custom_command(OUTPUT ${GONIO_PYTHON_PACKAGE_DIR}/${f}
                     COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/gonio/${f}
                             ${GONIO_PYTHON_PACKAGE_DIR}/${f}
                     DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gonio/${f})
  list(APPEND copied ${GONIO_PYTHON_PACKAGE_DIR}/${f})
endforeach()
add_custom_target(gonio_python_files ALL DEPENDS ${copied})
add_dependencies(gonio_python gonio_python_files)

install(TARGETS gonio_python LIBRARY DESTINATION ${GONIO_INSTALL_PYTHONDIR}/gonio COMPONENT python)
foreach(f IN LISTS gonio_python_files)
  install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/gonio/${f} DESTINATION ${GONIO_INSTALL_PYTHONDIR}/gonio
          COMPONENT python)
endforeach()
