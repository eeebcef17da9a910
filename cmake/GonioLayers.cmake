# The layers of gonio and which layers each may use (docs/architecture.md is the map). This table
# is the one statement of the rule: gonio_add_library links a layer's library to the libraries of
# the layers it uses and gives it only their public headers, and the layers.includes test checks
# every source file's includes against the same table.
#
# A layer LAYER has its public headers in include/gonio/LAYER/ and its library gonio_LAYER. Its
# include path holds one folder per layer it may use (a link to that layer's include/gonio/LAYER
# inside build/layer-include/LAYER/), never the whole include/ folder, so a header of a layer it
# may not use is not found.
#
# How to add a layer: a GONIO_LAYER_USES_<layer> line here (the layers it uses, lower layers
# first), a folder with a CMakeLists.txt calling gonio_add_library, an add_subdirectory in the
# top-level CMakeLists.txt, and its row in docs/architecture.md.
set(GONIO_LAYERS core drivers sim store fit acquisition output)
set(GONIO_LAYER_USES_core "")
set(GONIO_LAYER_USES_drivers core)
set(GONIO_LAYER_USES_sim core drivers)
set(GONIO_LAYER_USES_store core)
set(GONIO_LAYER_USES_fit core)
set(GONIO_LAYER_USES_acquisition core drivers sim store fit)
set(GONIO_LAYER_USES_output core store fit)
# Where each layer's sources live (a folder inside another layer's belongs to the inner layer).
set(GONIO_LAYER_DIR_core src/core)
set(GONIO_LAYER_DIR_drivers drivers)
set(GONIO_LAYER_DIR_sim drivers/sim)
set(GONIO_LAYER_DIR_store src/store)
set(GONIO_LAYER_DIR_fit src/fit)
set(GONIO_LAYER_DIR_acquisition src/acquisition)
set(GONIO_LAYER_DIR_output src/output)
# Third-party headers no public header may include: those libraries are linked PRIVATE.
set(GONIO_PRIVATE_INCLUDES ceres/ glog/ Imf Iex ImathBox OpenEXR/ libusb zlib.h png.h)

# gonio_add_library(<name> <layer> SOURCES <files...> | FOLDER <folder> [EXCLUDE <subfolder...>]):
# a static library of layer <layer>, from the given sources or every .cpp below <folder> (less the
# excluded subfolders), linked PUBLIC to the libraries of the layers it uses. Link third-party
# libraries PRIVATE unless a public header includes them.
function(gonio_add_library name layer)
  cmake_parse_arguments(ARG "" "FOLDER" "SOURCES;EXCLUDE" ${ARGN})
  if(NOT layer IN_LIST GONIO_LAYERS)
    message(FATAL_ERROR "gonio_add_library(${name}): '${layer}' is not a layer of GONIO_LAYERS")
  endif()
  set(sources ${ARG_SOURCES})
  if(ARG_FOLDER)
    file(GLOB_RECURSE found CONFIGURE_DEPENDS ${ARG_FOLDER}/*.cpp)
    foreach(sub IN LISTS ARG_EXCLUDE)
      list(FILTER found EXCLUDE REGEX "^${ARG_FOLDER}/${sub}/")
    endforeach()
    list(APPEND sources ${found})
  endif()
  add_library(${name} STATIC ${sources})
  add_library(gonio::${layer} ALIAS ${name})

  # The layer's own public headers, seen through a folder that holds nothing else.
  set(root ${PROJECT_BINARY_DIR}/layer-include/${layer})
  file(MAKE_DIRECTORY ${root}/gonio)
  if(EXISTS ${PROJECT_SOURCE_DIR}/include/gonio/${layer} AND NOT EXISTS ${root}/gonio/${layer})
    file(CREATE_LINK ${PROJECT_SOURCE_DIR}/include/gonio/${layer} ${root}/gonio/${layer} SYMBOLIC)
  endif()
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${root}> $<INSTALL_INTERFACE:include>)

  foreach(used IN LISTS GONIO_LAYER_USES_${layer})
    foreach(below IN LISTS GONIO_LAYER_USES_${used})
      if(NOT below IN_LIST GONIO_LAYER_USES_${layer})
        message(FATAL_ERROR "GonioLayers.cmake: ${layer} uses ${used}, which uses ${below}: list "
                            "${below} among the layers ${layer} uses")
      endif()
    endforeach()
    if(NOT TARGET gonio_${used})
      message(FATAL_ERROR "gonio_add_library(${name}): layer '${used}' must be added before '${layer}'")
    endif()
    target_link_libraries(${name} PUBLIC gonio_${used})
  endforeach()
  target_compile_features(${name} PUBLIC cxx_std_20)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  gonio_set_warnings(${name})
endfunction()

# Writes the layer table as a CMake script, for the layer check (tests/layers/check_layers.cmake).
function(gonio_write_layer_table file)
  set(text "# The layer table of cmake/GonioLayers.cmake, written at configure time.\n")
  foreach(var GONIO_LAYERS GONIO_PRIVATE_INCLUDES)
    string(APPEND text "set(${var} \"${${var}}\")\n")
  endforeach()
  foreach(layer IN LISTS GONIO_LAYERS)
    foreach(var USES DIR)
      string(APPEND text "set(GONIO_LAYER_${var}_${layer} \"${GONIO_LAYER_${var}_${layer}}\")\n")
    endforeach()
  endforeach()
  file(WRITE ${file} "${text}")
endfunction()
