# Benchmarks: every bench_<name>.cpp becomes the executable bench_<name>. Each prints its figures
# and the ratio against its baseline measured in the same run.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE gonio_all benchmark::benchmark)
  # Some benchmarks time Ceres and OpenEXR themselves as their baselines.
  target_link_libraries(${name} PRIVATE Ceres::ceres OpenEXR::OpenEXR)
  target_compile_definitions(${name} PRIVATE GONIO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  gonio_set_warnings(${name})
endforeach()
