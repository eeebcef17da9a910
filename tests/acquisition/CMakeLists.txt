# Acquisition layer tests: every test_*.cpp here joins one executable.
file(GLOB acquisition_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
if(acquisition_tests)
  gonio_add_test(gonio_acquisition_tests SOURCES ${acquisition_tests} LIBS gonio_acquisition)
endif()
# The fault policy's tests use its private header (src/acquisition/fault_policy.hpp).
if(TARGET gonio_acquisition_tests)
  target_include_directories(gonio_acquisition_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/acquisition)
endif()
