# gonio_core: geometry, samples, models, materials, CSV, plans.
gonio_add_library(gonio_core core FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
# Eigen and nlohmann_json appear in core's public headers.
target_link_libraries(gonio_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
# The reflectance models (src/core/models/) take their exact derivatives from Ceres's Jet, a
# header-only forward-mode dual number: only its headers are used, nothing is linked.
target_include_directories(gonio_core PRIVATE
                           $<TARGET_PROPERTY:Ceres::ceres,INTERFACE_INCLUDE_DIRECTORIES>)
target_compile_definitions(gonio_core PUBLIC GONIO_VERSION="${PROJECT_VERSION}")
