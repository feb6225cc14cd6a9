# The DDS tests build bodies with the simulator's body model and read factory calibrations from the test data.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim Threads::Threads nlohmann_json::nlohmann_json)
