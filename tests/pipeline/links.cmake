# The live capture test drives the stand-in rig through device/live_rig.h.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS kinmocap::device)
# The offline tracking test writes recordings with FFmpeg and OpenCV (tests/io/synthetic_recording.h).
list(APPEND KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} PkgConfig::FFMPEG)
