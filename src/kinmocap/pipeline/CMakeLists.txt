# Every .cc in this folder belongs to kinmocap_pipeline.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME pipeline
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::io kinmocap::device kinmocap::sync kinmocap::calib kinmocap::fusion kinmocap::filter
                   kinmocap::kinematics kinmocap::eval kinmocap::sim kinmocap::net kinmocap::sinks nlohmann_json::nlohmann_json
  PRIVATE_LINK_LIBS spdlog::spdlog)
