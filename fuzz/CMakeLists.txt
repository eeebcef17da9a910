# libFuzzer targets: every fuzz_<name>.cpp becomes the executable fuzz_<name> (clang only).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "GONIO_BUILD_FUZZ needs clang (use the 'fuzz' preset)")
endif()
file(GLOB fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(src ${fuzz_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  # Readers and protocol decoders (and the simulated devices some targets drive) live in these
  # layers; linking only them keeps the build short.
  target_link_libraries(${name} PRIVATE gonio_core gonio_drivers gonio_sim gonio_store)
endforeach()
