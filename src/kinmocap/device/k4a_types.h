// File: k4a_types.h
// -----------------------------------------------------------------------------
// The part of the Azure Kinect Sensor SDK's C API (libk4a 1.4) that kinmocap
// uses, declared in kinmocap's own words from the SDK's public documentation:
// include/k4a/k4atypes.h and include/k4a/k4a.h of microsoft/Azure-Kinect-Sensor-SDK
// v1.4.1 (the same headers Orbbec's K4A wrapper ships for Femto Bolt / Mega), and
// Microsoft's API reference pages (k4a_hardware_version_t, k4a_version_t,
// k4a_device_get_sync_jack, ...). The library itself is loaded at run time
// (device/k4a_library.h); nothing here links against it.
//
// Only plain C types cross the boundary: opaque handles, 32-bit enums, structs
// of fixed layout. The layout of every declared struct is checked below
// (size and field offsets as the documentation gives them on x86-64 / aarch64
// Linux), because a stand-in written from these same declarations could not
// catch a mistake here.
#pragma once

#include <cstddef>
#include <cstdint>

namespace kinmocap::k4a {

extern "C" {

// K4A_DECLARE_HANDLE: a pointer to an opaque struct.
struct k4a_device_s;
using k4a_device_t = k4a_device_s*;

// Every k4a enum is a C enum: 32 bits on the SDK's platforms.
enum k4a_result_t : std::int32_t { K4A_RESULT_SUCCEEDED = 0, K4A_RESULT_FAILED = 1 };
enum k4a_buffer_result_t : std::int32_t {
  K4A_BUFFER_RESULT_SUCCEEDED = 0,
  K4A_BUFFER_RESULT_FAILED = 1,
  K4A_BUFFER_RESULT_TOO_SMALL = 2,
};
enum k4a_firmware_build_t : std::int32_t { K4A_FIRMWARE_BUILD_RELEASE = 0, K4A_FIRMWARE_BUILD_DEBUG = 1 };
enum k4a_firmware_signature_t : std::int32_t {
  K4A_FIRMWARE_SIGNATURE_MSFT = 0,
  K4A_FIRMWARE_SIGNATURE_TEST = 1,
  K4A_FIRMWARE_SIGNATURE_UNSIGNED = 2,
};

struct k4a_version_t {
  std::uint32_t major;
  std::uint32_t minor;
  std::uint32_t iteration;
};

struct k4a_hardware_version_t {
  k4a_version_t rgb;           // colour camera firmware
  k4a_version_t depth;         // depth camera firmware
  k4a_version_t audio;         // audio (microphone array) firmware
  k4a_version_t depth_sensor;  // depth sensor
  k4a_firmware_build_t firmware_build;
  k4a_firmware_signature_t firmware_signature;
};

// The functions kinmocap calls (k4a.h), as function-pointer types for dlsym.
using k4a_device_get_installed_count_fn = std::uint32_t (*)();
using k4a_device_open_fn = k4a_result_t (*)(std::uint32_t index, k4a_device_t* device_handle);
using k4a_device_close_fn = void (*)(k4a_device_t device_handle);
// serial_number may be null: *serial_number_size then gets the size needed (with the terminating NUL) and the
// result is K4A_BUFFER_RESULT_TOO_SMALL.
using k4a_device_get_serialnum_fn = k4a_buffer_result_t (*)(k4a_device_t device_handle,
                                                            char* serial_number,
                                                            std::size_t* serial_number_size);
using k4a_device_get_version_fn = k4a_result_t (*)(k4a_device_t device_handle,
                                                   k4a_hardware_version_t* version);
using k4a_device_get_sync_jack_fn = k4a_result_t (*)(k4a_device_t device_handle,
                                                     bool* sync_in_jack_connected,
                                                     bool* sync_out_jack_connected);

}  // extern "C"

// The documented layouts.
static_assert(sizeof(k4a_result_t) == 4 && sizeof(k4a_buffer_result_t) == 4);
static_assert(sizeof(k4a_firmware_build_t) == 4 && sizeof(k4a_firmware_signature_t) == 4);
static_assert(sizeof(k4a_version_t) == 12 && alignof(k4a_version_t) == 4);
static_assert(offsetof(k4a_version_t, major) == 0 && offsetof(k4a_version_t, minor) == 4 &&
              offsetof(k4a_version_t, iteration) == 8);
static_assert(sizeof(k4a_hardware_version_t) == 56);
static_assert(offsetof(k4a_hardware_version_t, rgb) == 0 && offsetof(k4a_hardware_version_t, depth) == 12 &&
              offsetof(k4a_hardware_version_t, audio) == 24 &&
              offsetof(k4a_hardware_version_t, depth_sensor) == 36 &&
              offsetof(k4a_hardware_version_t, firmware_build) == 48 &&
              offsetof(k4a_hardware_version_t, firmware_signature) == 52);
static_assert(sizeof(k4a_device_t) == sizeof(void*));
static_assert(sizeof(bool) == 1, "k4a_device_get_sync_jack takes C99 bool* (1 byte)");

}  // namespace kinmocap::k4a
