# /kinmocap/<rig>/nodes: a node, its devices and its state. On DDS this topic is keyed by `node` (one instance
# per node), which a ROS 2 message cannot say: ROS 2 reads it as a keyless topic.
uint32 version
string<=64 node
int64 boot_id
string<=16 state  # waiting, started, stopped, failed
string<=256 text
int64 host_now_us
NodeDevice[<=9] devices
