# /kinmocap/<rig>/imu: one device's IMU samples since the last message.
uint32 version
string<=64 node
string<=64 serial
ImuSample[<=4096] samples
