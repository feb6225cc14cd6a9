# The DDS tests build bodies with the simulator's body model and read factory calibrations from the test data.
# rig_keys_test checks the keys with OpenSSL itself.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS kinmocap::sim Threads::Threads nlohmann_json::nlohmann_json OpenSSL::Crypto)
