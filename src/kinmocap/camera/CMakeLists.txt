# Every .cc in this folder belongs to kinmocap_camera.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME camera
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::skeleton
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json)
