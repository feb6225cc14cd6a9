kinmocap_add_library(NAME skeleton
  SRCS joints.cc rigid.cc body.cc
  PUBLIC_LINK_LIBS kinmocap::util Eigen3::Eigen)
