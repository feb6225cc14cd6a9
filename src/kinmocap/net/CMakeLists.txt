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
  PRIVATE_LINK_LIBS nlohmann_json::nlohmann_json OpenSSL::Crypto Threads::Threads)
target_include_directories(kinmocap_net PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_BINARY_DIR}>)
# DDS Security's builtin plugins, which Cyclone loads at run time when a participant is secure (Debian:
# libddsc0debian puts them in <libdir>/libddsc0debian/).
find_library(KINMOCAP_DDS_SECURITY_AUTH_PLUGIN NAMES dds_security_auth PATH_SUFFIXES libddsc0debian REQUIRED)
get_filename_component(dds_security_dir "${KINMOCAP_DDS_SECURITY_AUTH_PLUGIN}" DIRECTORY)
target_compile_definitions(kinmocap_net PRIVATE KINMOCAP_DDS_SECURITY_DIR="${dds_security_dir}")
