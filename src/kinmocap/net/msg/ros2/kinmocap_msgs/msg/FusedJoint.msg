float32[3] position_mm       # the rig's master colour camera frame
float32[4] orientation_wxyz
uint8 confidence
float32 sigma_mm             # 1-sigma position uncertainty, 0 if unknown
uint32 contributing_devices  # bit d: device d of the fused stream was used
bool predicted               # filled by prediction, not observed
