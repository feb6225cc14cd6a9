string<=64 serial
bool connected
float32 fps
float32 tracker_latency_ms
int64 tracker_dropped
int64 frames_published
int64 frames_dropped
