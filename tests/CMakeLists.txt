# The GoogleTest suite, one executable per layer, all run through ctest.
include(GoogleTest)
find_package(GTest REQUIRED)
foreach(layer core drivers fit store acquisition output cli)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${layer}/CMakeLists.txt)
    add_subdirectory(${layer})
  endif()
endforeach()
