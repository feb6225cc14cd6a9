# projection_test compares against cv::projectPoints; calibration_test edits real calibration text as JSON;
# stream_sanitizer_test fuses a simulated person (fusion, sim) to show a sanitized joint makes no phantom.
set(KINMOCAP_TEST_EXTRA_LIBS ${OpenCV_LIBS} nlohmann_json::nlohmann_json kinmocap::fusion kinmocap::sim)
