# gonio_store: the OpenEXR-based compact store and MERL / ALTA / CSV interchange. OpenEXR stays
# behind the layer's public headers.
gonio_add_library(gonio_store store FOLDER ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(gonio_store PRIVATE OpenEXR::OpenEXR)
