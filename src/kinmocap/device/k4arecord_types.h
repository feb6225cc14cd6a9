// File: k4arecord_types.h
// -----------------------------------------------------------------------------
// The record part of the Azure Kinect Sensor SDK 1.4's C API (libk4arecord.so.1.4,
// the library k4arecorder writes its .mkv files with), declared in kinmocap's own
// words from the SDK's public header include/k4arecord/record.h of
// microsoft/Azure-Kinect-Sensor-SDK v1.4.1 (the same header Orbbec's K4A wrapper
// ships) and Microsoft's API reference. Loaded at run time
// (device/k4arecord_library.h); nothing here links against it.
//
// The SDK's rules, as record.h documents them: tags and the IMU track are added
// before k4a_record_write_header; captures and IMU samples are written after it;
// the caller serializes the calls on one handle (the library is not thread-safe per
// recording); k4a_record_close finishes the file and frees the handle.
#pragma once

#include "kinmocap/device/k4a_types.h"

namespace kinmocap::k4a {

extern "C" {

// K4A_DECLARE_HANDLE(k4a_record_t).
struct k4a_record_s;
using k4a_record_t = k4a_record_s*;

// Opens a new recording file for writing; the device's calibration and serial, and the configuration's modes,
// go into its header. device_config is passed by value.
using k4a_record_create_fn = k4a_result_t (*)(const char* path,
                                              k4a_device_t device,
                                              const k4a_device_configuration_t device_config,
                                              k4a_record_t* recording_handle);
// A global tag (name, value); before the header only.
using k4a_record_add_tag_fn = k4a_result_t (*)(k4a_record_t recording_handle,
                                               const char* name,
                                               const char* value);
// Adds the IMU track; before the header only.
using k4a_record_add_imu_track_fn = k4a_result_t (*)(k4a_record_t recording_handle);
using k4a_record_write_header_fn = k4a_result_t (*)(k4a_record_t recording_handle);
// Writes the images of a capture (after the header); the capture stays the caller's.
using k4a_record_write_capture_fn = k4a_result_t (*)(k4a_record_t recording_handle,
                                                     k4a_capture_t capture_handle);
// Writes one IMU sample (after the header, with the IMU track); the sample is passed by value.
using k4a_record_write_imu_sample_fn = k4a_result_t (*)(k4a_record_t recording_handle,
                                                        k4a_imu_sample_t imu_sample);
using k4a_record_flush_fn = k4a_result_t (*)(k4a_record_t recording_handle);
// Finishes the file and releases the handle.
using k4a_record_close_fn = void (*)(k4a_record_t recording_handle);

}  // extern "C"

static_assert(sizeof(k4a_record_t) == sizeof(void*));

}  // namespace kinmocap::k4a
