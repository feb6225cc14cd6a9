# Every .cc in this folder belongs to kinmocap_calib.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME calib
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::model ${OpenCV_LIBS}
  PRIVATE_LINK_LIBS Ceres::ceres)
