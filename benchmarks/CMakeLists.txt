# One Google Benchmark executable per benchmarks/<name>_benchmark.cc; each declares its links in
# benchmarks/<name>_benchmark.links (one target name per line), default kinmocap::pipeline.
file(GLOB benchmark_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cc")
foreach(source IN LISTS benchmark_sources)
  get_filename_component(stem ${source} NAME_WE)
  set(links_file "${CMAKE_CURRENT_SOURCE_DIR}/${stem}.links")
  if(EXISTS ${links_file})
    file(STRINGS ${links_file} links)
  else()
    set(links kinmocap::pipeline)
  endif()
  set(available TRUE)
  foreach(link IN LISTS links)
    string(REPLACE "::" "_" link_target ${link})
    if(NOT TARGET ${link_target})
      set(available FALSE)
    endif()
  endforeach()
  if(available)
    kinmocap_add_benchmark(NAME ${stem} SRCS ${source} LINK_LIBS ${links})
  endif()
endforeach()

# The offline tracker's benchmark runs against the stand-in SDK libraries (device/standin).
if(TARGET offline_tracker_benchmark)
  target_compile_definitions(offline_tracker_benchmark PRIVATE
      KINMOCAP_K4A_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4a_standin>"
      KINMOCAP_K4ABT_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4abt_standin>")
  add_dependencies(offline_tracker_benchmark kinmocap_k4a_standin kinmocap_k4abt_standin)
endif()
