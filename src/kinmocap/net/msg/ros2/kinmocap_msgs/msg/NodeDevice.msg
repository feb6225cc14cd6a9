string<=64 serial
bool sync_in
bool sync_out
string info_json  # the device's metadata and factory calibration: a kinmocap device sidecar (JSON)
