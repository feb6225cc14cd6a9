# Blender (Debian's `blender`, scripts/install-deps) as an independent reader of the BVH files kinmocap reads
# and writes, and of their FBX round trip (docs/formats.md, "Checking BVH and FBX with Blender").

# kinmocap's side: every frame's joint and End Site positions from kinmocap's BVH reader and forward kinematics.
add_executable(bvh_dump bvh_dump.cc)
target_link_libraries(bvh_dump PRIVATE kinmocap::io kinmocap::sim)
kinmocap_set_flags(bvh_dump)

# kinmocap_add_blender_bvh_test(NAME <test> BVH <file> REFERENCE <csv> MAX_MM <mm> [MM_PER_UNIT <mm>]
#                               [FBX_MAX_MM <mm>] [FIXTURES_REQUIRED <fixtures>])
# Blender imports <file> and must agree with <csv> (compare_positions.py's layout, e.g. the positions
# kinmocap wrote the BVH from) within MAX_MM; its FBX round trip must agree with the BVH import within
# FBX_MAX_MM (default 0.2). MM_PER_UNIT converts the CSV's length unit to mm (default 1: a BVH in mm).
# FIXTURES_REQUIRED names the test(s) that write <file> and <csv>. Skips (exit 77) where Blender is not
# installed, except under CI=true, where that fails.
function(kinmocap_add_blender_bvh_test)
  cmake_parse_arguments(ARG "" "NAME;BVH;REFERENCE;MAX_MM;MM_PER_UNIT;FBX_MAX_MM" "FIXTURES_REQUIRED" ${ARGN})
  if(NOT ARG_MM_PER_UNIT)
    set(ARG_MM_PER_UNIT 1)
  endif()
  if(NOT ARG_FBX_MAX_MM)
    set(ARG_FBX_MAX_MM 0.2)
  endif()
  string(REPLACE "/" "_" work ${ARG_NAME})
  add_test(NAME ${ARG_NAME}
           COMMAND bash ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/bvh_blender_test.sh --bvh ${ARG_BVH}
                   --reference ${ARG_REFERENCE} --max-mm ${ARG_MAX_MM} --mm-per-unit ${ARG_MM_PER_UNIT}
                   --fbx-max-mm ${ARG_FBX_MAX_MM} --work ${CMAKE_CURRENT_BINARY_DIR}/${work})
  set_tests_properties(${ARG_NAME} PROPERTIES LABELS "BLENDER" TIMEOUT 300 SKIP_RETURN_CODE 77)
  if(ARG_FIXTURES_REQUIRED)
    set_tests_properties(${ARG_NAME} PROPERTIES FIXTURES_REQUIRED "${ARG_FIXTURES_REQUIRED}")
  endif()
endfunction()

# The real CMU take, whole (1247 frames at 120 Hz, 31 joints + 7 End Sites), read by kinmocap (bvh_dump) and
# by Blender's importer, and Blender's FBX round trip of it. Measured (docs/formats.md): kinmocap vs Blender
# max 0.073 mm (an End Site at a gimbal-locked Euler angle in Blender's float32 pose; joints <= 0.0005 mm), RMS
# 0.0005 mm; FBX vs BVH max 0.036 mm. The limits leave room for other compilers and Blender builds and are
# still far below what a real bug gives (one frame off: max 81 mm, RMS 5.9 mm).
add_test(NAME blender/cmu_bvh
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bvh_blender_test.sh --bvh-dump $<TARGET_FILE:bvh_dump>
                 --bvh ${PROJECT_SOURCE_DIR}/tests/data/cmu-bvh-131/131_02.bvh --mm-per-unit 56.444
                 --max-mm 0.2 --max-rms-mm 0.005 --fbx-max-mm 0.2 --work ${CMAKE_CURRENT_BINARY_DIR}/cmu_bvh)
set_tests_properties(blender/cmu_bvh PROPERTIES LABELS "BLENDER" TIMEOUT 300 SKIP_RETURN_CODE 77)

# A small hand-written BVH: the rotation orders ZYX, XYZ, YZX and ZXY, angles near +-90 degrees, a zero-length
# End Site (Blender invents a bone tail there) and 3 frames (the importer leaves scene.frame_end at 250).
# Measured: 1e-6 mm (BVH units taken as mm).
add_test(NAME blender/rotation_orders
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bvh_blender_test.sh --bvh-dump $<TARGET_FILE:bvh_dump>
                 --bvh ${CMAKE_CURRENT_SOURCE_DIR}/rotation_orders.bvh --max-mm 0.001 --fbx-max-mm 0.001
                 --work ${CMAKE_CURRENT_BINARY_DIR}/rotation_orders)
set_tests_properties(blender/rotation_orders PROPERTIES LABELS "BLENDER" TIMEOUT 300 SKIP_RETURN_CODE 77)

# kinmocap's BVH writer read by Blender: simulator truth with fixed bones (bvh_export_fixture.cc), fitted and
# written as `kinmocap export` does (cm), must come back from Blender's importer within 1 mm of the truth
# (issue 14: <= 1 mm where bone lengths are constant), and its FBX round trip within 0.2 mm of the import.
add_executable(bvh_export_fixture bvh_export_fixture.cc)
target_link_libraries(bvh_export_fixture PRIVATE kinmocap::io kinmocap::sim)
kinmocap_set_flags(bvh_export_fixture)
add_test(NAME blender/kinmocap_bvh_fixture
         COMMAND bvh_export_fixture ${CMAKE_CURRENT_BINARY_DIR}/kinmocap_export.bvh
                 ${CMAKE_CURRENT_BINARY_DIR}/kinmocap_export_truth.csv)
set_tests_properties(blender/kinmocap_bvh_fixture PROPERTIES LABELS "BLENDER" FIXTURES_SETUP kinmocap_bvh)
kinmocap_add_blender_bvh_test(NAME blender/kinmocap_bvh BVH ${CMAKE_CURRENT_BINARY_DIR}/kinmocap_export.bvh
                              REFERENCE ${CMAKE_CURRENT_BINARY_DIR}/kinmocap_export_truth.csv MAX_MM 1
                              MM_PER_UNIT 10 FIXTURES_REQUIRED kinmocap_bvh)
