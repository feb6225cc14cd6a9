# kinmocap_device: the vendors' SDKs loaded at run time (dlopen), behind a small C++ interface.
file(GLOB sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
kinmocap_add_library(NAME device
  SRCS ${sources}
  PUBLIC_LINK_LIBS kinmocap::camera kinmocap::model
  PRIVATE_LINK_LIBS ${CMAKE_DL_LIBS} Threads::Threads)

# The stand-in libk4a (standin/k4a_standin.cc: kinmocap's own emulation, no hardware), built as
# libk4a.so.1.4 with the real SONAME in a folder of its own; tests and `kinmocap devices` find it through
# KINMOCAP_K4A_LIBRARY. Its colour images' JPEG is encoded with FFmpeg's shared libavcodec (never kinmocap's
# static libraries; not OpenCV, whose codec registry pulls in GDAL's locks, which ThreadSanitizer reports).
# Not installed.
pkg_check_modules(KINMOCAP_STANDIN_FFMPEG REQUIRED IMPORTED_TARGET libavcodec libavutil)
add_library(kinmocap_k4a_standin SHARED standin/k4a_standin.cc)
target_include_directories(kinmocap_k4a_standin PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(kinmocap_k4a_standin PRIVATE PkgConfig::KINMOCAP_STANDIN_FFMPEG)
set_target_properties(kinmocap_k4a_standin PROPERTIES
  OUTPUT_NAME k4a VERSION 1.4.1 SOVERSION 1.4
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/standin"
  CXX_VISIBILITY_PRESET hidden)
kinmocap_set_flags(kinmocap_k4a_standin)

# The stand-in libk4abt (standin/k4abt_standin.cc), built as libk4abt.so.1.1 with the real SONAME beside the
# stand-in libk4a, and linked against it as the real tracker is linked against libk4a.so.1.4. Not installed.
add_library(kinmocap_k4abt_standin SHARED standin/k4abt_standin.cc)
target_include_directories(kinmocap_k4abt_standin PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(kinmocap_k4abt_standin PRIVATE kinmocap_k4a_standin)
set_target_properties(kinmocap_k4abt_standin PROPERTIES
  OUTPUT_NAME k4abt VERSION 1.1.2 SOVERSION 1.1
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/standin"
  CXX_VISIBILITY_PRESET hidden)
kinmocap_set_flags(kinmocap_k4abt_standin)

# The stand-in libk4arecord (standin/k4arecord_standin.cc), built as libk4arecord.so.1.4 with the real SONAME
# beside the stand-in libk4a and linked against it, as the SDK's record library is linked against
# libk4a.so.1.4; it writes Matroska through FFmpeg's shared libraries (never kinmocap's static libraries).
# `kinmocap capture --record-raw` and the device tests load it by path. Not installed.
pkg_check_modules(KINMOCAP_RECORD_FFMPEG REQUIRED IMPORTED_TARGET libavformat libavcodec libavutil)
add_library(kinmocap_k4arecord_standin SHARED standin/k4arecord_standin.cc)
target_include_directories(kinmocap_k4arecord_standin PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(kinmocap_k4arecord_standin PRIVATE kinmocap_k4a_standin PkgConfig::KINMOCAP_RECORD_FFMPEG)
set_target_properties(kinmocap_k4arecord_standin PROPERTIES
  OUTPUT_NAME k4arecord VERSION 1.4.1 SOVERSION 1.4
  LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/standin"
  CXX_VISIBILITY_PRESET hidden)
kinmocap_set_flags(kinmocap_k4arecord_standin)
# Optimized whatever the build type: it converts every depth and IR pixel of every capture it records.
target_compile_options(kinmocap_k4arecord_standin PRIVATE -O2)
