# Tests of the store layer: codecs, MERL / ALTA / CSV interchange, the OpenEXR store file,
# tabulated materials.
file(GLOB store_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
gonio_add_test(gonio_store_tests SOURCES ${store_tests} LIBS gonio_store OpenEXR::OpenEXR)
if(GONIO_SANITIZE)
  target_compile_definitions(gonio_store_tests PRIVATE GONIO_SANITIZE=1)
endif()
# The entropy coder's tests reach its private header (src/store/entropy.hpp).
target_include_directories(gonio_store_tests PRIVATE ${PROJECT_SOURCE_DIR}/src/store)
