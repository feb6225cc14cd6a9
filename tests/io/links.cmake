# io tests use OpenCV (images) and FFmpeg (recordings) directly, and SQLite (damaging session files).
list(APPEND KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} PkgConfig::FFMPEG SQLite::SQLite3)
