# /kinmocap/<rig>/control: the server's start barrier.
uint32 version
int64 server_boot_id
string<=32 command  # start-subordinates, start-master
ChainDevice[<=9] chain
