# Tests of the Phong fitter.
file(GLOB fit_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
gonio_add_test(gonio_fit_tests SOURCES ${fit_tests} LIBS gonio_fit Ceres::ceres)
if(GONIO_SANITIZE)
  target_compile_definitions(gonio_fit_tests PRIVATE GONIO_FIT_TESTS_SMALL=1)
endif()
# Some tests check the fitter's internal building blocks directly.
target_include_directories(gonio_fit_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/fit)
