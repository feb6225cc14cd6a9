string<=64 serial
uint8 role  # 0 standalone, 1 master, 2 subordinate
int64 depth_delay_off_color_us
int64 subordinate_delay_off_master_us
