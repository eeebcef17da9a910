file(GLOB core_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
gonio_add_test(gonio_core_tests SOURCES ${core_tests} LIBS gonio_core)
