# gonio_output: export to renderers, preview rendering, plots and the HTML report. Ceres (the
# model conversions), OpenEXR and zlib stay behind the layer's public headers.
find_package(ZLIB REQUIRED)
gonio_add_library(gonio_output output FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_output PRIVATE Ceres::ceres OpenEXR::OpenEXR ZLIB::ZLIB)
