# /kinmocap/<rig>/clock: the server's clock probe.
uint32 version
int64 server_boot_id
int64 server_host_us
