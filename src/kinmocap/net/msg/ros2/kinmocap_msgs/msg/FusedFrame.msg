# /kinmocap/<rig>/fused: the fusion server's bodies, one message per synchronized set (kinmocap serve).
uint32 version
int64 frame_index      # counts the fused frames of this server run from 0
int64 timestamp_us     # the master's device clock
uint32 devices_present # bit d: device d had a frame in this set
int64 publish_host_us  # the server's steady clock
FusedBody[<=16] bodies
