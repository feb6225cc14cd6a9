// File: k4abt_types.h
// -----------------------------------------------------------------------------
// The part of the Azure Kinect Body Tracking SDK's C API (libk4abt 1.1) that
// kinmocap uses, declared in kinmocap's own words from the SDK's documentation:
// the k4abt.h / k4abttypes.h headers shipped with Body Tracking SDK 1.1.x and
// Microsoft's API reference (k4abt_tracker_configuration_t, k4abt_skeleton_t,
// k4abt_tracker_create, ...). Version note: copies of these headers in other
// repositories follow SDK 1.0, whose k4abt_tracker_configuration_t has no
// model_path and whose processing modes are GPU / CPU only; 1.1 added model_path
// (lite or full model) and the GPU_CUDA / GPU_TENSORRT / GPU_DIRECTML modes, and is
// what is declared here. Loaded at run time (device/k4abt_library.h).
//
// Layouts are checked below (size and field offsets on x86-64 / aarch64 Linux).
#pragma once

#include "kinmocap/device/k4a_types.h"

#include <cstddef>
#include <cstdint>

namespace kinmocap::k4a {

extern "C" {

struct k4abt_tracker_s;
using k4abt_tracker_t = k4abt_tracker_s*;
struct k4abt_frame_s;
using k4abt_frame_t = k4abt_frame_s*;  // one tracker result: the bodies of one capture

inline constexpr int K4ABT_JOINT_COUNT = 32;
inline constexpr std::uint32_t K4ABT_INVALID_BODY_ID = 0xFFFFFFFFu;

enum k4abt_sensor_orientation_t : std::int32_t {
  K4ABT_SENSOR_ORIENTATION_DEFAULT = 0,
  K4ABT_SENSOR_ORIENTATION_CLOCKWISE90 = 1,
  K4ABT_SENSOR_ORIENTATION_COUNTERCLOCKWISE90 = 2,
  K4ABT_SENSOR_ORIENTATION_FLIP180 = 3,
};
enum k4abt_tracker_processing_mode_t : std::int32_t {
  K4ABT_TRACKER_PROCESSING_MODE_GPU = 0,  // the platform's default GPU runtime (CUDA on Linux)
  K4ABT_TRACKER_PROCESSING_MODE_CPU = 1,
  K4ABT_TRACKER_PROCESSING_MODE_GPU_CUDA = 2,
  K4ABT_TRACKER_PROCESSING_MODE_GPU_TENSORRT = 3,
  K4ABT_TRACKER_PROCESSING_MODE_GPU_DIRECTML = 4,  // Windows only
};
enum k4abt_joint_confidence_level_t : std::int32_t {
  K4ABT_JOINT_CONFIDENCE_NONE = 0,
  K4ABT_JOINT_CONFIDENCE_LOW = 1,
  K4ABT_JOINT_CONFIDENCE_MEDIUM = 2,
  K4ABT_JOINT_CONFIDENCE_HIGH = 3,
  K4ABT_JOINT_CONFIDENCE_LEVELS_COUNT = 4,
};

// Passed to k4abt_tracker_create by value. model_path: null for the SDK's default (full) model.
struct k4abt_tracker_configuration_t {
  k4abt_sensor_orientation_t sensor_orientation;
  k4abt_tracker_processing_mode_t processing_mode;
  std::int32_t gpu_device_id;
  const char* model_path;
};

struct k4abt_joint_t {
  k4a_float3_t position;         // mm, depth camera
  k4a_quaternion_t orientation;  // normalized, w x y z
  k4abt_joint_confidence_level_t confidence_level;
};

struct k4abt_skeleton_t {
  k4abt_joint_t joints[K4ABT_JOINT_COUNT];
};

struct k4abt_body_t {
  std::uint32_t id;
  k4abt_skeleton_t skeleton;
};

using k4abt_tracker_create_fn = k4a_result_t (*)(const k4a_calibration_t* sensor_calibration,
                                                 k4abt_tracker_configuration_t config,
                                                 k4abt_tracker_t* tracker_handle);
using k4abt_tracker_destroy_fn = void (*)(k4abt_tracker_t tracker_handle);
using k4abt_tracker_set_temporal_smoothing_fn = void (*)(k4abt_tracker_t tracker_handle,
                                                         float smoothing_factor);
// The tracker takes its own reference to the capture: the caller may release it at once.
using k4abt_tracker_enqueue_capture_fn = k4a_wait_result_t (*)(k4abt_tracker_t tracker_handle,
                                                               k4a_capture_t sensor_capture_handle,
                                                               std::int32_t timeout_in_ms);
using k4abt_tracker_pop_result_fn = k4a_wait_result_t (*)(k4abt_tracker_t tracker_handle,
                                                          k4abt_frame_t* body_frame_handle,
                                                          std::int32_t timeout_in_ms);
// After shutdown: enqueue fails, pop returns what is left and then K4A_WAIT_RESULT_FAILED.
using k4abt_tracker_shutdown_fn = void (*)(k4abt_tracker_t tracker_handle);
using k4abt_frame_release_fn = void (*)(k4abt_frame_t body_frame_handle);
using k4abt_frame_get_num_bodies_fn = std::uint32_t (*)(k4abt_frame_t body_frame_handle);
using k4abt_frame_get_body_skeleton_fn = k4a_result_t (*)(k4abt_frame_t body_frame_handle,
                                                          std::uint32_t index,
                                                          k4abt_skeleton_t* skeleton);
using k4abt_frame_get_body_id_fn = std::uint32_t (*)(k4abt_frame_t body_frame_handle, std::uint32_t index);
using k4abt_frame_get_device_timestamp_usec_fn = std::uint64_t (*)(k4abt_frame_t body_frame_handle);

}  // extern "C"

static_assert(sizeof(k4abt_tracker_t) == sizeof(void*) && sizeof(k4abt_frame_t) == sizeof(void*));
static_assert(sizeof(k4abt_sensor_orientation_t) == 4 && sizeof(k4abt_tracker_processing_mode_t) == 4 &&
              sizeof(k4abt_joint_confidence_level_t) == 4);
static_assert(sizeof(k4abt_tracker_configuration_t) == 24 &&
              offsetof(k4abt_tracker_configuration_t, sensor_orientation) == 0 &&
              offsetof(k4abt_tracker_configuration_t, processing_mode) == 4 &&
              offsetof(k4abt_tracker_configuration_t, gpu_device_id) == 8 &&
              offsetof(k4abt_tracker_configuration_t, model_path) == 16);
static_assert(sizeof(k4abt_joint_t) == 32 && offsetof(k4abt_joint_t, position) == 0 &&
              offsetof(k4abt_joint_t, orientation) == 12 && offsetof(k4abt_joint_t, confidence_level) == 28);
static_assert(sizeof(k4abt_skeleton_t) == 1024 && offsetof(k4abt_skeleton_t, joints) == 0);
static_assert(sizeof(k4abt_body_t) == 1028 && offsetof(k4abt_body_t, id) == 0 &&
              offsetof(k4abt_body_t, skeleton) == 4);

}  // namespace kinmocap::k4a
