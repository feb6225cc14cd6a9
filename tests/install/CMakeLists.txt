# Installs the built tree into a temporary prefix and builds and runs a small consumer program
# (consumer/) against it, once through find_package(kinmocap) + kinmocap::kinmocap and once through
# `pkg-config --cflags --libs --static kinmocap` (issue 12). Needs the whole tree built (the test
# installs it as it is), so it runs after `ninja`, like every other test.
set(kinmocap_sanitize_flags "")
if(ASAN_ENABLED)
  list(APPEND kinmocap_sanitize_flags -fsanitize=address -fno-omit-frame-pointer)
endif()
if(UBSAN_ENABLED)
  list(APPEND kinmocap_sanitize_flags -fsanitize=undefined -fno-sanitize-recover=undefined)
endif()
list(JOIN kinmocap_sanitize_flags " " kinmocap_sanitize_flags)

add_test(NAME install/consumer_test
         COMMAND ${CMAKE_COMMAND} -E env
                 "KINMOCAP_BUILD_DIR=${CMAKE_BINARY_DIR}"
                 "KINMOCAP_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
                 "KINMOCAP_WORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_test"
                 "KINMOCAP_CMAKE=${CMAKE_COMMAND}"
                 "KINMOCAP_GENERATOR=${CMAKE_GENERATOR}"
                 "KINMOCAP_CXX=${CMAKE_CXX_COMPILER}"
                 "KINMOCAP_CXX_LAUNCHER=${CMAKE_CXX_COMPILER_LAUNCHER}"
                 "KINMOCAP_SANITIZE_FLAGS=${kinmocap_sanitize_flags}"
                 bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh)
set_tests_properties(install/consumer_test PROPERTIES LABELS "INTEGRATION" TIMEOUT 600)
