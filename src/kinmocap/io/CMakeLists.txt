# Every .cc in this folder belongs to kinmocap_io.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME io
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::camera kinmocap::sim kinmocap::sync kinmocap::calib kinmocap::fusion kinmocap::kinematics kinmocap::eval ${OpenCV_LIBS}
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json PkgConfig::FFMPEG SQLite::SQLite3)
