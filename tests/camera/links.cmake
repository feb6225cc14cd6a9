# projection_test compares against cv::projectPoints; calibration_test edits real calibration text as JSON.
set(KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} nlohmann_json::nlohmann_json)
