# gonio_fit: Ceres fitting of the Phong model. Ceres stays behind the layer's public headers.
gonio_add_library(gonio_fit fit FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_fit PRIVATE Ceres::ceres PUBLIC Threads::Threads)
