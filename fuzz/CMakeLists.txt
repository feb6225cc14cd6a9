# libFuzzer targets, one per parser or network decoder: fuzz/<name>_fuzzer.cc -> executable <name>_fuzzer.
# Configure with clang: CXX=clang++ cmake -DFUZZERS_ENABLED=ON ... (scripts/run-fuzzers does this).
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "FUZZERS_ENABLED needs clang (CXX=clang++)")
endif()
file(GLOB fuzzer_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_fuzzer.cc")
foreach(source IN LISTS fuzzer_sources)
  get_filename_component(stem ${source} NAME_WE)
  add_executable(${stem} ${source})
  target_link_libraries(${stem} PRIVATE kinmocap::io kinmocap::sinks)
  target_compile_options(${stem} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${stem} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
