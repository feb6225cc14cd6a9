# Helper functions that give every kinmocap target the same flags.
#   kinmocap_add_library(NAME <module> SRCS ... [PUBLIC_LINK_LIBS ...] [PRIVATE_LINK_LIBS ...])
#     -> static library kinmocap_<module>, alias kinmocap::<module>
#   kinmocap_add_test(NAME <module>/<file>_test SRCS ... LINK_LIBS ... [LABELS ...])
#   kinmocap_add_benchmark(NAME <name> SRCS ... LINK_LIBS ...)
# Every library is installed (lib/, its headers under include/kinmocap/<module>/) and exported as
# kinmocap::<module> in the kinmocapTargets export set (see the install section of CMakeLists.txt).

include(GNUInstallDirs)

# Include directories, install rules and export name shared by static and header-only libraries.
function(kinmocap_install_library target module)
  if(module STREQUAL "kinmocap")
    message(FATAL_ERROR "A module may not be called 'kinmocap': kinmocap::kinmocap is the umbrella target")
  endif()
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    set(scope INTERFACE)
  else()
    set(scope PUBLIC)
  endif()
  target_include_directories(${target} ${scope}
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
      $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${module})
  install(TARGETS ${target} EXPORT kinmocapTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT kinmocap_development)
  install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/
          DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/kinmocap/${module}
          COMPONENT kinmocap_development
          FILES_MATCHING PATTERN "*.h")
  set_property(GLOBAL APPEND PROPERTY KINMOCAP_LIBRARY_TARGETS ${target})
endfunction()

function(kinmocap_set_flags target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                                           $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor>
                                           $<$<COMPILE_LANGUAGE:CXX>:-Wno-deprecated-enum-enum-conversion>)
  if(WERROR_ENABLED)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(ASAN_ENABLED)
    target_compile_options(${target} PUBLIC -fsanitize=address -fno-omit-frame-pointer)
    target_link_options(${target} PUBLIC -fsanitize=address)
  endif()
  if(TSAN_ENABLED)
    if(ASAN_ENABLED)
      message(FATAL_ERROR "TSAN_ENABLED and ASAN_ENABLED cannot be combined")
    endif()
    target_compile_options(${target} PUBLIC -fsanitize=thread)
    target_link_options(${target} PUBLIC -fsanitize=thread)
    # ThreadSanitizer does not model std::atomic_thread_fence (GCC: -Wtsan), which Asio's handler invocation
    # uses; without it Asio's ordering rests on its scheduler's mutex, which ThreadSanitizer does see.
    target_compile_definitions(${target} PUBLIC BOOST_ASIO_DISABLE_FENCED_BLOCK)
  endif()
  if(UBSAN_ENABLED)
    target_compile_options(${target} PUBLIC -fsanitize=undefined -fno-sanitize-recover=undefined)
    target_link_options(${target} PUBLIC -fsanitize=undefined)
  endif()
endfunction()

function(kinmocap_add_library)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;PUBLIC_LINK_LIBS;PRIVATE_LINK_LIBS" ${ARGN})
  set(target kinmocap_${ARG_NAME})
  if(NOT ARG_SRCS)
    # Header-only so far.
    add_library(${target} INTERFACE)
    target_link_libraries(${target} INTERFACE ${ARG_PUBLIC_LINK_LIBS})
    add_library(kinmocap::${ARG_NAME} ALIAS ${target})
    kinmocap_install_library(${target} ${ARG_NAME})
    return()
  endif()
  add_library(${target} STATIC ${ARG_SRCS})
  add_library(kinmocap::${ARG_NAME} ALIAS ${target})
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_LINK_LIBS} PRIVATE ${ARG_PRIVATE_LINK_LIBS})
  kinmocap_set_flags(${target})
  kinmocap_install_library(${target} ${ARG_NAME})
endfunction()

function(kinmocap_add_test)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS;LABELS" ${ARGN})
  string(REPLACE "/" "_" target ${ARG_NAME})
  add_executable(${target} ${ARG_SRCS})
  target_link_libraries(${target} PRIVATE ${ARG_LINK_LIBS} GTest::gmock GTest::gtest_main)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${target} PRIVATE
      KINMOCAP_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
      KINMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  kinmocap_set_flags(${target})
  if(KINMOCAP_TEST_OPTIMIZATION)
    # Appended after CMAKE_CXX_FLAGS_<CONFIG>, so it wins: the test code itself (the library it tests keeps
    # the build type's level).
    target_compile_options(${target} PRIVATE ${KINMOCAP_TEST_OPTIMIZATION})
  endif()
  add_test(NAME ${ARG_NAME} COMMAND ${target})
  if(NOT ARG_LABELS)
    set(ARG_LABELS UNIT)
  endif()
  set_tests_properties(${ARG_NAME} PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT 600)
endfunction()

function(kinmocap_add_benchmark)
  cmake_parse_arguments(ARG "" "NAME" "SRCS;LINK_LIBS" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SRCS})
  target_link_libraries(${ARG_NAME} PRIVATE ${ARG_LINK_LIBS} benchmark::benchmark benchmark::benchmark_main)
  target_include_directories(${ARG_NAME} PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(${ARG_NAME} PRIVATE
      KINMOCAP_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
      KINMOCAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  kinmocap_set_flags(${ARG_NAME})
endfunction()
