# quality_test reads the real k4abt CSV (io/k4abt_csv_reader.h).
list(APPEND KINMOCAP_TEST_EXTRA_LIBS kinmocap::io)
