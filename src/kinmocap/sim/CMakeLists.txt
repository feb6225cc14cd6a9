# Every .cc in this folder belongs to kinmocap_sim.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME sim
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::camera ${OpenCV_LIBS}
  PRIVATE_LINK_LIBS )
