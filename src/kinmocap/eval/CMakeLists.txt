# Every .cc in this folder belongs to kinmocap_eval.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME eval
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::fusion kinmocap::kinematics kinmocap::sim
  PRIVATE_LINK_LIBS )
