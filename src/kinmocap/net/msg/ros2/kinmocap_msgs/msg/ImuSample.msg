int64 acc_timestamp_us
float32[3] acc_mps2
int64 gyro_timestamp_us
float32[3] gyro_radps
float32 temperature_c
