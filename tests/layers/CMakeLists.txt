# The layer rule of cmake/GonioLayers.cmake, checked on the sources (check_layers.cmake), and
# the check itself on a small tree that breaks the rule in each way it detects.
gonio_write_layer_table(${CMAKE_CURRENT_BINARY_DIR}/layer_table.cmake)
add_test(NAME layers.includes
         COMMAND ${CMAKE_COMMAND} -DTABLE=${CMAKE_CURRENT_BINARY_DIR}/layer_table.cmake
                 -DROOT=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
add_test(NAME layers.check_names_each_violation
         COMMAND ${CMAKE_COMMAND} -DTABLE=${CMAKE_CURRENT_SOURCE_DIR}/fixture/layer_table.cmake
                 -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/fixture
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/check_layers.cmake)
set_tests_properties(layers.check_names_each_violation PROPERTIES
  PASS_REGULAR_EXPRESSION
  "lower.hpp: a public header includes a private dependency.*lower.hpp: layer core may not include fit's header.*upper.cpp: a library throws or names the command line's UsageError.*upper.cpp: includes another layer's internal header by a relative path.*4 violation")
