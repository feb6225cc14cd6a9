# The server tests talk HTTP with Boost.Beast's client side.
list(APPEND KINMOCAP_TEST_EXTRA_LIBS Boost::headers Threads::Threads nlohmann_json::nlohmann_json)
