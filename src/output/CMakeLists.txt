# gonio_output: export to renderers, preview rendering, plots and the HTML report.
find_package(ZLIB REQUIRED)
gonio_add_library(gonio_output ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_output PUBLIC gonio_core gonio_store gonio_fit Ceres::ceres
                                          OpenEXR::OpenEXR ZLIB::ZLIB)
