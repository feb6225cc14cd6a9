# io tests use OpenCV (images) and FFmpeg (recordings) directly.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} PkgConfig::FFMPEG)
