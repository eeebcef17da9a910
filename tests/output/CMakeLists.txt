# Tests of the output layer: images, meshes, the renderer, exports checked by real consumers
# (Assimp, the Khronos glTF-Validator, an XML parser), plots and the HTML report in Chromium.
find_package(assimp REQUIRED)
find_package(EXPAT REQUIRED)
file(GLOB output_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
gonio_add_test(gonio_output_tests SOURCES ${output_tests} LIBS gonio_output assimp::assimp
               EXPAT::EXPAT OpenEXR::OpenEXR)
target_compile_definitions(gonio_output_tests PRIVATE
                           GONIO_JS_TOOLS="${PROJECT_SOURCE_DIR}/tools/js")
# test_cli_output.cpp runs the gonio executable.
target_compile_definitions(gonio_output_tests PRIVATE GONIO_EXE="$<TARGET_FILE:gonio>")
add_dependencies(gonio_output_tests gonio)
# The grammar checks use std::regex; GCC 12 with -fsanitize=address reports false
# -Wmaybe-uninitialized inside libstdc++'s regex (GCC documents that warning as prone to false
# positives under the sanitizers). Keep it a warning there.
if(GONIO_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(gonio_output_tests PRIVATE -Wno-error=maybe-uninitialized)
endif()
