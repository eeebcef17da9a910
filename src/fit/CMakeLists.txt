# gonio_fit: Ceres fitting of the Phong model.
gonio_add_library(gonio_fit ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_fit PUBLIC gonio_core Ceres::ceres Threads::Threads)
