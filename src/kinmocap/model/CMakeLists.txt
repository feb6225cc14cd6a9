# model/: the data types the pipeline stages exchange (synchronized sets, rig calibration, fused bodies),
# header-only, below every algorithm module (docs/architecture.md).
kinmocap_add_library(NAME model
  PUBLIC_LINK_LIBS kinmocap::skeleton kinmocap::camera)
