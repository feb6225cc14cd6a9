# One test executable per tests/<module>/<file>_test.cc, linked against kinmocap::<module>.
# CTest names are <module>/<file>_test. Module folders may add extra links in tests/<module>/links.cmake
# (a file that sets KINMOCAP_TEST_EXTRA_LIBS).
foreach(module IN LISTS KINMOCAP_MODULES)
  if(NOT TARGET kinmocap_${module})
    continue()
  endif()
  file(GLOB test_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/*_test.cc")
  set(KINMOCAP_TEST_EXTRA_LIBS "")
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/links.cmake")
    include("${CMAKE_CURRENT_SOURCE_DIR}/${module}/links.cmake")
  endif()
  foreach(source IN LISTS test_sources)
    get_filename_component(stem ${source} NAME_WE)
    kinmocap_add_test(NAME ${module}/${stem} SRCS ${source}
                      LINK_LIBS kinmocap::${module} ${KINMOCAP_TEST_EXTRA_LIBS})
  endforeach()
endforeach()

# Tests whose own code must keep up with a real-time stream (the fast WebSocket client parses ~1000 frames of
# 12 kB JSON a second) keep -O1 when KINMOCAP_TEST_OPTIMIZATION lowers the tests' (the last -O wins).
if(KINMOCAP_TEST_OPTIMIZATION AND TARGET sinks_live_stream_server_test)
  target_compile_options(sinks_live_stream_server_test PRIVATE -O1)
endif()

# The device tests load the stand-in libk4a (src/kinmocap/device/standin) by its SONAME path.
if(TARGET device_connected_devices_test)
  target_compile_definitions(device_connected_devices_test PRIVATE
      KINMOCAP_K4A_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4a_standin>")
  add_dependencies(device_connected_devices_test kinmocap_k4a_standin)
endif()
# kinmocap_test_uses_standins(TARGET): the test loads the stand-in libk4a and libk4abt by their SONAME paths
# (KINMOCAP_K4A_STANDIN, KINMOCAP_K4ABT_STANDIN) and is built after them.
function(kinmocap_test_uses_standins target)
  target_compile_definitions(${target} PRIVATE
      KINMOCAP_K4A_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4a_standin>"
      KINMOCAP_K4ABT_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4abt_standin>")
  add_dependencies(${target} kinmocap_k4a_standin kinmocap_k4abt_standin)
endfunction()
if(TARGET device_live_rig_test)
  kinmocap_test_uses_standins(device_live_rig_test)
endif()

# Raw recording: the three stand-ins, and kinmocap's own Matroska reader (io) to read the files back.
if(TARGET device_record_raw_test)
  kinmocap_test_uses_standins(device_record_raw_test)
  target_compile_definitions(device_record_raw_test PRIVATE
      KINMOCAP_K4ARECORD_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4arecord_standin>")
  target_link_libraries(device_record_raw_test PRIVATE kinmocap::io)
  add_dependencies(device_record_raw_test kinmocap_k4arecord_standin)
endif()

# The live capture's pipeline test plays the stand-in SDK libraries too; `kinmocap track`'s pipeline tracks
# synthetic recordings with the stand-in tracker.
if(TARGET pipeline_live_capture_test)
  kinmocap_test_uses_standins(pipeline_live_capture_test)
  set_tests_properties(pipeline/live_capture_test PROPERTIES LABELS "LIVE")
  kinmocap_test_uses_standins(pipeline_offline_tracking_test)
  # The live rig recording raw, then tracked offline: the record stand-in too.
  kinmocap_test_uses_standins(pipeline_record_and_track_test)
  target_compile_definitions(pipeline_record_and_track_test PRIVATE
      KINMOCAP_K4ARECORD_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4arecord_standin>")
  add_dependencies(pipeline_record_and_track_test kinmocap_k4arecord_standin)
  set_tests_properties(pipeline/record_and_track_test PROPERTIES LABELS "LIVE")
endif()

# An independent DDS participant in C on Cyclone's own API, with its own idlc build of the message IDL
# (tests/net/dds_peer.c): it reads the fused topic of `kinmocap serve` and sends malformed messages
# (apps/kinmocap/tests/distributed_test.sh).
if(TARGET kinmocap_net)
  idlc_generate(TARGET kinmocap_peer_msgs FILES "${PROJECT_SOURCE_DIR}/src/kinmocap/net/msg/kinmocap_msgs.idl"
                DEFAULT_EXTENSIBILITY final)
  add_executable(kinmocap_dds_peer net/dds_peer.c)
  target_link_libraries(kinmocap_dds_peer PRIVATE kinmocap_peer_msgs CycloneDDS::ddsc)
endif()

# The ROS 2 messages shipped beside the IDL say what the IDL says.
add_test(NAME net/ros2_msgs_test COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/net/ros2_msgs_test.py ${PROJECT_SOURCE_DIR})
set_tests_properties(net/ros2_msgs_test PROPERTIES LABELS UNIT TIMEOUT 60)

# End-to-end tests: simulator -> full pipeline -> ground truth.
if(TARGET kinmocap_pipeline)
  file(GLOB integration_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/integration/*_test.cc")
  set(KINMOCAP_TEST_EXTRA_LIBS "")
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/integration/links.cmake")
    include("${CMAKE_CURRENT_SOURCE_DIR}/integration/links.cmake")
  endif()
  foreach(source IN LISTS integration_sources)
    get_filename_component(stem ${source} NAME_WE)
    kinmocap_add_test(NAME integration/${stem} SRCS ${source}
                      LINK_LIBS kinmocap::pipeline ${KINMOCAP_TEST_EXTRA_LIBS} LABELS INTEGRATION)
  endforeach()
endif()
# The command line's tests (the commands called directly, and the built binary driven end to end) live
# beside it, in apps/kinmocap/tests.
# Installing the library and building a program against it (find_package and pkg-config).
add_subdirectory(install)
# Blender as an independent reader of BVH and FBX files (label BLENDER; needs Debian's blender).
add_subdirectory(blender)
# No module includes one above it; the algorithm modules are peers over model/ (docs/architecture.md).
add_test(NAME layering_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/layering_test.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(layering_test PROPERTIES LABELS UNIT)
# Chromium as an independent reader of the browser viewer (label BROWSER; needs Debian's chromium and web/).
add_subdirectory(browser)
