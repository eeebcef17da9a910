# gonio_store: the OpenEXR-based compact store and MERL / ALTA / CSV interchange.
gonio_add_library(gonio_store ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_store PUBLIC gonio_core OpenEXR::OpenEXR)
