# Drives the built `kinmocap` binary end to end: happy paths and bad input (one error line, non-zero exit).
add_test(NAME cli/commands_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/commands_test.sh $<TARGET_FILE:kinmocap>
                 ${PROJECT_SOURCE_DIR}/../shared/data)
set_tests_properties(cli/commands_test PROPERTIES LABELS "INTEGRATION" TIMEOUT 900)
