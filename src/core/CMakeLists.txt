# gonio_core: geometry, samples, models, materials, CSV, plans.
gonio_add_library(gonio_core core FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
# Eigen and nlohmann_json appear in core's public headers.
target_link_libraries(gonio_core PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_definitions(gonio_core PUBLIC GONIO_VERSION="${PROJECT_VERSION}")
