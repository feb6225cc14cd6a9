# /kinmocap/<rig>/body_frames: one device's tracker output for one capture (kinmocap node).
uint32 version
string<=64 node
string<=64 serial
int64 device_timestamp_us  # the device's clock: the time base of synchronization
int64 capture_index        # per device, counting every capture it delivered (gaps are drops)
int64 host_timestamp_us    # the node's steady clock when the tracker's result arrived
int64 tracker_latency_us
int64 publish_host_us      # the node's steady clock when it was published
Body[<=16] bodies
