cmake_minimum_required(VERSION 3.25)
# C: the DDS message code that Cyclone DDS's idlc generates (src/kinmocap/net) is C.
project(kinmocap VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TESTS_ENABLED "Build the unit and integration tests" ON)
option(BENCHMARKS_ENABLED "Build the Google Benchmark executables" ON)
option(FUZZERS_ENABLED "Build libFuzzer targets (needs clang)" OFF)
option(ASAN_ENABLED "Build with AddressSanitizer" OFF)
option(UBSAN_ENABLED "Build with UndefinedBehaviorSanitizer" OFF)
option(TSAN_ENABLED "Build with ThreadSanitizer (not together with ASAN_ENABLED)" OFF)
option(WERROR_ENABLED "Treat compiler warnings as errors" OFF)
option(CCACHE_ENABLED "Use ccache when it is installed" ON)
# The optimization of the test executables' own code, e.g. -O0 (scripts/run-tests: under the sanitizers a
# test file at -O0 compiles in about half the time of -O1, and the library it tests keeps the build type's
# level). Empty: the build type's.
set(KINMOCAP_TEST_OPTIMIZATION "" CACHE STRING "Compiler flags for the test executables' own code (e.g. -O0)")

if(CCACHE_ENABLED)
  find_program(CCACHE_PROGRAM ccache)
  if(CCACHE_PROGRAM)
    set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
    set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  endif()
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(kinmocap_targets)

if(FUZZERS_ENABLED)
  # Instrument the libraries for coverage-guided fuzzing; the fuzzer main is linked per target.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco)
find_package(Ceres REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(Threads REQUIRED)
find_package(SQLite3 REQUIRED)  # the session file (io/session_store.h); CMake's FindSQLite3: SQLite::SQLite3
find_package(Boost 1.74 REQUIRED)  # Boost.Beast / Asio (header-only) for the servers of sinks/
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil libswscale)
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)  # OSC over UDP for the VMC sender (sinks/vmc_sender.h)
# Eclipse Cyclone DDS (C API, and its idlc for the message types) for the capture nodes and the fusion server
# (src/kinmocap/net); Debian 12: 0.10.2.
find_package(CycloneDDS 0.10 REQUIRED)
# OpenSSL's libcrypto makes the keys of a secure rig (net/rig_keys.h, `kinmocap rig-keys`); Debian 12: 3.0.
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)

if(TESTS_ENABLED)
  find_package(GTest REQUIRED)
  enable_testing()
endif()
if(BENCHMARKS_ENABLED)
  find_package(benchmark REQUIRED)
endif()

# Modules in dependency order (docs/architecture.md). A module folder that does not exist yet is skipped.
set(KINMOCAP_MODULES util skeleton camera model device sim sync calib fusion filter kinematics eval io net sinks pipeline)
foreach(module IN LISTS KINMOCAP_MODULES)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/src/kinmocap/${module}/CMakeLists.txt")
    add_subdirectory(src/kinmocap/${module})
  endif()
endforeach()

if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/apps/kinmocap/CMakeLists.txt")
  add_subdirectory(apps/kinmocap)
endif()
if(TESTS_ENABLED)
  add_subdirectory(tests)
endif()
if(BENCHMARKS_ENABLED)
  add_subdirectory(benchmarks)
endif()
if(FUZZERS_ENABLED)
  add_subdirectory(fuzz)
endif()

# Installation as a library (docs/library.md): every kinmocap_<module> is exported as kinmocap::<module>
# (cmake/kinmocap_targets.cmake installs each one and its headers), kinmocap::kinmocap links them all;
# find_package(kinmocap) through lib/cmake/kinmocap/kinmocapConfig.cmake, pkg-config through kinmocap.pc.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
get_property(kinmocap_library_targets GLOBAL PROPERTY KINMOCAP_LIBRARY_TARGETS)
add_library(kinmocap_umbrella INTERFACE)
target_link_libraries(kinmocap_umbrella INTERFACE ${kinmocap_library_targets})
target_compile_features(kinmocap_umbrella INTERFACE cxx_std_20)
set_target_properties(kinmocap_umbrella PROPERTIES EXPORT_NAME kinmocap)
add_library(kinmocap::kinmocap ALIAS kinmocap_umbrella)
install(TARGETS kinmocap_umbrella EXPORT kinmocapTargets COMPONENT kinmocap_development)

set(KINMOCAP_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/kinmocap" CACHE STRING
    "Where kinmocapConfig.cmake is installed, relative to the prefix")
# The same dependencies as the find_package calls above (for kinmocapConfig.cmake.in).
set(KINMOCAP_OPENCV_COMPONENTS "core imgproc imgcodecs calib3d aruco")
set(KINMOCAP_FFMPEG_MODULES "libavformat libavcodec libavutil libswscale")
set(KINMOCAP_LIBLO_MODULES "liblo")
install(EXPORT kinmocapTargets NAMESPACE kinmocap:: DESTINATION ${KINMOCAP_INSTALL_CMAKEDIR}
        COMPONENT kinmocap_development)
configure_package_config_file(cmake/kinmocapConfig.cmake.in
    "${CMAKE_CURRENT_BINARY_DIR}/kinmocapConfig.cmake"
    INSTALL_DESTINATION ${KINMOCAP_INSTALL_CMAKEDIR})
write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/kinmocapConfigVersion.cmake"
    VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/kinmocapConfig.cmake"
              "${CMAKE_CURRENT_BINARY_DIR}/kinmocapConfigVersion.cmake"
        DESTINATION ${KINMOCAP_INSTALL_CMAKEDIR} COMPONENT kinmocap_development)

# kinmocap.pc: the static libraries highest module first (dependents before their dependencies).
set(KINMOCAP_PC_LIBS "")
foreach(module IN LISTS KINMOCAP_MODULES)
  if(TARGET kinmocap_${module})
    get_target_property(type kinmocap_${module} TYPE)
    if(type STREQUAL "STATIC_LIBRARY")
      set(KINMOCAP_PC_LIBS "-lkinmocap_${module} ${KINMOCAP_PC_LIBS}")
    endif()
  endif()
endforeach()
string(STRIP "${KINMOCAP_PC_LIBS}" KINMOCAP_PC_LIBS)
# Private dependencies: Ceres (no ceres.pc on Debian: -lceres and what Ceres::ceres links, see
# CeresTargets.cmake), then FFmpeg as pkg-config gives it for shared linking (FFMPEG_LDFLAGS, without the
# compiler's own library directories), then liblo (the VMC sender) the same way.
set(KINMOCAP_PC_LIBS_PRIVATE
    "-lceres -lglog -lgflags -lspqr -lcholmod -lcxsparse -llapack -lblas -lf77blas -latlas -pthread -lddsc -lcrypto")
foreach(flag IN LISTS FFMPEG_LDFLAGS LIBLO_LDFLAGS)
  if(flag MATCHES "^-L(.*)$" AND CMAKE_MATCH_1 IN_LIST CMAKE_CXX_IMPLICIT_LINK_DIRECTORIES)
    continue()
  endif()
  string(APPEND KINMOCAP_PC_LIBS_PRIVATE " ${flag}")
endforeach()
pkg_check_modules(KINMOCAP_PC_SPDLOG QUIET spdlog fmt)
if(KINMOCAP_PC_SPDLOG_FOUND)
  set(KINMOCAP_PC_REQUIRES_PRIVATE "spdlog fmt")
else()
  set(KINMOCAP_PC_REQUIRES_PRIVATE "")
  string(APPEND KINMOCAP_PC_LIBS_PRIVATE " -lspdlog -lfmt")
endif()
# SQLite (kinmocap_io's session file): Debian's sqlite3.pc, else the library CMake found.
pkg_check_modules(KINMOCAP_PC_SQLITE QUIET sqlite3)
if(KINMOCAP_PC_SQLITE_FOUND)
  string(APPEND KINMOCAP_PC_REQUIRES_PRIVATE " sqlite3")
  string(STRIP "${KINMOCAP_PC_REQUIRES_PRIVATE}" KINMOCAP_PC_REQUIRES_PRIVATE)
else()
  string(APPEND KINMOCAP_PC_LIBS_PRIVATE " -lsqlite3")
endif()
foreach(dir IN ITEMS LIBDIR INCLUDEDIR)
  if(IS_ABSOLUTE "${CMAKE_INSTALL_${dir}}")
    set(KINMOCAP_PC_${dir} "${CMAKE_INSTALL_${dir}}")
  else()
    set(KINMOCAP_PC_${dir} "\${prefix}/${CMAKE_INSTALL_${dir}}")
  endif()
endforeach()
# The prefix is the one given at install time (cmake --install --prefix DIR), so the file is configured
# twice: everything else now, the prefix when it is installed.
set(KINMOCAP_PC_PREFIX "@KINMOCAP_PC_PREFIX@")
configure_file(cmake/kinmocap.pc.in "${CMAKE_CURRENT_BINARY_DIR}/kinmocap.pc.in" @ONLY)
install(CODE "
  set(KINMOCAP_PC_PREFIX \"\${CMAKE_INSTALL_PREFIX}\")
  configure_file(\"${CMAKE_CURRENT_BINARY_DIR}/kinmocap.pc.in\" \"${CMAKE_CURRENT_BINARY_DIR}/kinmocap.pc\" @ONLY)
" COMPONENT kinmocap_development)
install(FILES "${CMAKE_CURRENT_BINARY_DIR}/kinmocap.pc" DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
        COMPONENT kinmocap_development)
