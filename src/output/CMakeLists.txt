# gonio_output: export to renderers, preview rendering, plots and the HTML report.
gonio_add_library(gonio_output ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_output PUBLIC gonio_core gonio_store gonio_fit)
