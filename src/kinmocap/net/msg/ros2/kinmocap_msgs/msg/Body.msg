# One body of a device's tracker output.
uint32 id          # the device's tracker id
Joint[32] joints   # k4abt_joint_id_t order
