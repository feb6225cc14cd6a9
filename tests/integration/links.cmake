# board_recording_test writes synthetic recordings (tests/io/synthetic_recording.h) with FFmpeg and OpenCV.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} PkgConfig::FFMPEG)
