# Acquisition layer tests: every test_*.cpp here joins one executable.
file(GLOB acquisition_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(acquisition_tests)
  gonio_add_test(gonio_acquisition_tests SOURCES ${acquisition_tests} LIBS gonio_acquisition)
endif()
