# kinmocap_net: the capture nodes and the fusion server over DDS (Eclipse Cyclone DDS, C API). The message
# types are IDL (msg/kinmocap_msgs.idl) compiled to C by Cyclone's idlc at build time; the generated C is
# compiled into this library; its header (kinmocap_msgs.h) is this module's own, never in a public header.
idlc_generate(TARGET kinmocap_msgs_idl FILES "${CMAKE_CURRENT_SOURCE_DIR}/msg/kinmocap_msgs.idl"
              DEFAULT_EXTENSIBILITY final)
get_target_property(msgs_sources kinmocap_msgs_idl INTERFACE_SOURCES)
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME net
  SRCS ${sources} ${msgs_sources}
  PUBLIC_LINK_LIBS kinmocap::io kinmocap::model kinmocap::camera kinmocap::skeleton CycloneDDS::ddsc
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json Threads::Threads)
target_include_directories(kinmocap_net PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>)
