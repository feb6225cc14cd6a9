# /kinmocap/<rig>/health: once a second per node; echo_* answer the server's clock probe (Clock).
uint32 version
string<=64 node
int64 boot_id
int64 host_now_us
int64 echo_server_host_us
int64 echo_received_host_us
DeviceHealth[<=9] devices
