add_executable(kinmocap main.cc)
target_link_libraries(kinmocap PRIVATE kinmocap::pipeline CLI11::CLI11 spdlog::spdlog)
kinmocap_set_flags(kinmocap)
install(TARGETS kinmocap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT kinmocap_runtime)
