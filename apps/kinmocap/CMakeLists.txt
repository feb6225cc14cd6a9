# The command line: main.cc parses arguments, the command implementations (commands/, one file per
# subcommand) wire the library's stages to files. The commands are a static library of their own so that
# tests (tests/) and benchmarks call them directly; it is part of the program, not of the installed library.
file(GLOB command_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cc")
add_library(kinmocap_commands STATIC ${command_sources})
add_library(kinmocap::commands ALIAS kinmocap_commands)
target_include_directories(kinmocap_commands PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(kinmocap_commands PUBLIC kinmocap::pipeline kinmocap::sinks kinmocap::device nlohmann_json::nlohmann_json
                                        PRIVATE spdlog::spdlog)
target_compile_definitions(kinmocap_commands PRIVATE KINMOCAP_VERSION="${PROJECT_VERSION}")
kinmocap_set_flags(kinmocap_commands)
# The commands compiled a few per unit: each file parses the same heavy headers (CLI11, nlohmann-json, Eigen,
# spdlog, the pipeline), which dominates their compile time (docs/benchmarks.md "Build time").
option(KINMOCAP_UNITY_COMMANDS "Compile the CLI's commands as unity builds (batches of files)" ON)
if(KINMOCAP_UNITY_COMMANDS)
  set_target_properties(kinmocap_commands PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
endif()

add_executable(kinmocap main.cc)
target_link_libraries(kinmocap PRIVATE kinmocap::commands CLI11::CLI11 spdlog::spdlog)
kinmocap_set_flags(kinmocap)
# The stand-in libk4a and libk4abt come with every build of the program (no hardware: `kinmocap devices` and
# `kinmocap capture --simulated-rig` against them).
add_dependencies(kinmocap kinmocap_k4a_standin kinmocap_k4abt_standin kinmocap_k4arecord_standin)
install(TARGETS kinmocap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT kinmocap_runtime)

if(TESTS_ENABLED)
  add_subdirectory(tests)
endif()
