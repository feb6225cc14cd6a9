# Every .cc in this folder belongs to kinmocap_kinematics.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME kinematics
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::model
  PRIVATE_LINK_LIBS )
