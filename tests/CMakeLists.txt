# The test suite, all run through ctest: a GoogleTest executable per layer (tests/<layer>/), the
# end-to-end tests of the gonio executable (tests/cli/), and checks of the tree itself (the layer
# rule in tests/layers/, the set-up's requirements in tests/setup/).
include(GoogleTest)
find_package(GTest REQUIRED)
file(GLOB test_folders LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(folder IN LISTS test_folders)
  if(EXISTS ${folder}/CMakeLists.txt)
    add_subdirectory(${folder})
  endif()
endforeach()
