# One tracker joint (k4abt_joint_t), in the sending device's depth camera frame.
float32[3] position_mm
float32[4] orientation_wxyz  # unit quaternion
uint8 confidence             # k4abt_joint_confidence_level_t: 0 none, 1 low, 2 medium, 3 high
