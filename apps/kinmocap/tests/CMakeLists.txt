# The command line's tests. The commands called directly (C++, GoogleTest) and the built binary driven end
# to end (bash scripts, with cli_lib.sh).

# kinmocap_add_cli_script_test(NAME): NAME.sh run as `bash NAME.sh KINMOCAP TEST_DATA_DIR`.
function(kinmocap_add_cli_script_test name)
  add_test(NAME cli/${name}
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${name}.sh $<TARGET_FILE:kinmocap> ${PROJECT_SOURCE_DIR}/tests/data)
  set_tests_properties(cli/${name} PROPERTIES LABELS "INTEGRATION" TIMEOUT 900)
endfunction()

# The command implementations called directly: arguments, messages, outputs against the simulator's truth.
kinmocap_add_test(NAME cli/commands_impl_test SRCS commands_impl_test.cc
                  LINK_LIBS kinmocap::commands LABELS INTEGRATION)

# calibrate --board on synthetic k4arecorder recordings (written with FFmpeg and OpenCV,
# tests/io/synthetic_recording.h) against the truth of their rendering.
kinmocap_add_test(NAME cli/board_recording_test SRCS board_recording_test.cc
                  LINK_LIBS kinmocap::commands ${OpenCV_LIBS} PkgConfig::FFMPEG LABELS INTEGRATION)

# overlay on the real k4arecorder recording of the test data, the MP4 decoded back with FFmpeg and the joints
# projected independently with OpenCV.
kinmocap_add_test(NAME cli/overlay_command_test SRCS overlay_command_test.cc
                  LINK_LIBS kinmocap::commands ${OpenCV_LIBS} PkgConfig::FFMPEG LABELS INTEGRATION)

# track on synthetic recordings of a simulated rig with the stand-in SDK libraries (device/standin).
kinmocap_add_test(NAME cli/track_command_test SRCS track_command_test.cc
                  LINK_LIBS kinmocap::commands ${OpenCV_LIBS} PkgConfig::FFMPEG LABELS INTEGRATION)
target_compile_definitions(cli_track_command_test PRIVATE
    KINMOCAP_K4A_STANDIN="$<TARGET_SONAME_FILE:kinmocap_k4a_standin>")
add_dependencies(cli_track_command_test kinmocap_k4a_standin kinmocap_k4abt_standin)

# Drives the built `kinmocap` binary end to end: happy paths and bad input (one error line, non-zero exit).
kinmocap_add_cli_script_test(commands_test)

# `kinmocap devices` against the stand-in libk4a (src/kinmocap/device/standin): roles from the sync jacks,
# firmware, warnings, no device, no SDK.
add_test(NAME cli/devices_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/devices_test.sh $<TARGET_FILE:kinmocap>
                 $<TARGET_SONAME_FILE:kinmocap_k4a_standin>)
set_tests_properties(cli/devices_test PROPERTIES LABELS "INTEGRATION" TIMEOUT 300)

# The board calibration commands (issue 5): simulate-board -> calibrate --board against the truth, real
# stereo images, a real recording, bad input.
kinmocap_add_cli_script_test(board_commands_test)

# A rig from several takes and a rig that moved (issue 13): calibrate with two take folders, check-calibration
# of an unmoved take (exit 0) and of one with a subordinate moved 40 mm (exit 3), bad input (exit 1).
kinmocap_add_cli_script_test(check_calibration_test)

# The accuracy scenario suite (issue 6) in its small form: exits non-zero when any goal (kinmocap's fusion
# never worse than the paper's rule or the best device, half the paper's error when turning, no identity
# switch when two people cross, no duplicate, the filter's jitter and lag) is not met.
add_test(NAME cli/bench_accuracy_small
         COMMAND $<TARGET_FILE:kinmocap> -q bench-accuracy --small
                 --cmu-scenario ${PROJECT_SOURCE_DIR}/scenarios/cmu_walk.json
                 --json ${CMAKE_CURRENT_BINARY_DIR}/bench_accuracy_small.json)
set_tests_properties(cli/bench_accuracy_small PROPERTIES LABELS "INTEGRATION" TIMEOUT 900)

# No command destroys data (issue 11): outputs that are inputs / links / special files refused; outputs
# replaced as one unit under kill -9, SIGINT, SIGTERM and a file-size limit; simulate's folder rules.
kinmocap_add_cli_script_test(output_safety_test)

# Finite but impossible values (issue 11): limits on headers, calibrations and sidecars are errors; impossible
# samples are dropped with one warning per kind (--strict: errors); a damaged recording calibration.
kinmocap_add_cli_script_test(implausible_input_test)

# Bit-for-bit outputs of the demo, the small suite and the command chain against committed digests
# (issue 12: refactors that change no algorithm change no byte). The digests are those of the CI build
# (scripts/run-tests: GCC, RelWithDebInfo -O1, ASan+UBSan); other builds may round differently, so the test
# exists only there. After an intended change: bash output_digests_test.sh KINMOCAP output_digests.txt --update
if(ASAN_ENABLED AND UBSAN_ENABLED AND CMAKE_BUILD_TYPE STREQUAL "RelWithDebInfo" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_test(NAME cli/output_digests_test
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/output_digests_test.sh $<TARGET_FILE:kinmocap>
                   ${CMAKE_CURRENT_SOURCE_DIR}/output_digests.txt)
  set_tests_properties(cli/output_digests_test PROPERTIES LABELS "INTEGRATION" TIMEOUT 900)
endif()

# `kinmocap capture --simulated-rig` and `replay` against the stand-in SDK libraries (no hardware): real time,
# about a minute.
add_test(NAME cli/capture_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/capture_test.sh $<TARGET_FILE:kinmocap>)
set_tests_properties(cli/capture_test PROPERTIES LABELS "INTEGRATION;LIVE" TIMEOUT 600)

# A rig over several PCs (`kinmocap node` x 3, `kinmocap serve`, an independent DDS participant in C) as
# processes on loopback, with a node killed and restarted, a node paused and the server restarted: about 2 min.
# The secure run's C peer configures DDS Security by Cyclone's XML, naming the plugins' folder.
get_filename_component(dds_security_dir "${KINMOCAP_DDS_SECURITY_AUTH_PLUGIN}" DIRECTORY)
add_test(NAME cli/distributed_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/distributed_test.sh $<TARGET_FILE:kinmocap>
                 $<TARGET_FILE:kinmocap_dds_peer> ${dds_security_dir})
set_tests_properties(cli/distributed_test PROPERTIES LABELS "INTEGRATION;LIVE" TIMEOUT 600)
