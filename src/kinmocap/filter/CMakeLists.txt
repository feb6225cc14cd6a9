# Every .cc in this folder belongs to kinmocap_filter.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME filter
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::fusion
  PRIVATE_LINK_LIBS )
