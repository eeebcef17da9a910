# The gonio command-line tool: one executable, one source file per group of sub-commands.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(gonio ${cli_sources})
target_link_libraries(gonio PRIVATE gonio_core gonio_drivers gonio_store gonio_fit
                                    gonio_acquisition gonio_output CLI11::CLI11)
gonio_set_warnings(gonio)

# Every library, for tests and benchmarks.
add_library(gonio_all INTERFACE)
target_link_libraries(gonio_all INTERFACE gonio_core gonio_drivers gonio_store gonio_fit
                                          gonio_acquisition gonio_output)
