# Warnings-as-errors for gonio's own targets: gonio_set_warnings(<target>).
function(gonio_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Werror)
endfunction()

# gonio_add_test(<name> SOURCES ... LIBS ...): a GoogleTest executable registered with ctest.
function(gonio_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE GONIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gonio_set_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
