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
struct k4a_capture_s;
using k4a_capture_t = k4a_capture_s*;  // one capture: a depth, colour and IR image taken together
struct k4a_image_s;
using k4a_image_t = k4a_image_s*;

// K4A_WAIT_INFINITE: a timeout_in_ms that never expires.
inline constexpr std::int32_t K4A_WAIT_INFINITE = -1;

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

enum k4a_wait_result_t : std::int32_t {
  K4A_WAIT_RESULT_SUCCEEDED = 0,
  K4A_WAIT_RESULT_FAILED = 1,  // the device is gone (unplugged) or not started
  K4A_WAIT_RESULT_TIMEOUT = 2,
};
enum k4a_wired_sync_mode_t : std::int32_t {
  K4A_WIRED_SYNC_MODE_STANDALONE = 0,
  K4A_WIRED_SYNC_MODE_MASTER = 1,
  K4A_WIRED_SYNC_MODE_SUBORDINATE = 2,
};
enum k4a_depth_mode_t : std::int32_t {
  K4A_DEPTH_MODE_OFF = 0,
  K4A_DEPTH_MODE_NFOV_2X2BINNED = 1,
  K4A_DEPTH_MODE_NFOV_UNBINNED = 2,
  K4A_DEPTH_MODE_WFOV_2X2BINNED = 3,
  K4A_DEPTH_MODE_WFOV_UNBINNED = 4,
  K4A_DEPTH_MODE_PASSIVE_IR = 5,
};
enum k4a_color_resolution_t : std::int32_t {
  K4A_COLOR_RESOLUTION_OFF = 0,
  K4A_COLOR_RESOLUTION_720P = 1,
  K4A_COLOR_RESOLUTION_1080P = 2,
  K4A_COLOR_RESOLUTION_1440P = 3,
  K4A_COLOR_RESOLUTION_1536P = 4,
  K4A_COLOR_RESOLUTION_2160P = 5,
  K4A_COLOR_RESOLUTION_3072P = 6,
};
enum k4a_image_format_t : std::int32_t {
  K4A_IMAGE_FORMAT_COLOR_MJPG = 0,
  K4A_IMAGE_FORMAT_COLOR_NV12 = 1,
  K4A_IMAGE_FORMAT_COLOR_YUY2 = 2,
  K4A_IMAGE_FORMAT_COLOR_BGRA32 = 3,
  K4A_IMAGE_FORMAT_DEPTH16 = 4,
  K4A_IMAGE_FORMAT_IR16 = 5,
  K4A_IMAGE_FORMAT_CUSTOM8 = 6,
  K4A_IMAGE_FORMAT_CUSTOM16 = 7,
  K4A_IMAGE_FORMAT_CUSTOM = 8,
};
enum k4a_fps_t : std::int32_t {
  K4A_FRAMES_PER_SECOND_5 = 0,
  K4A_FRAMES_PER_SECOND_15 = 1,
  K4A_FRAMES_PER_SECOND_30 = 2
};
enum k4a_color_control_command_t : std::int32_t {
  K4A_COLOR_CONTROL_EXPOSURE_TIME_ABSOLUTE = 0,  // µs
  K4A_COLOR_CONTROL_AUTO_EXPOSURE_PRIORITY = 1,  // deprecated
  K4A_COLOR_CONTROL_BRIGHTNESS = 2,
  K4A_COLOR_CONTROL_CONTRAST = 3,
  K4A_COLOR_CONTROL_SATURATION = 4,
  K4A_COLOR_CONTROL_SHARPNESS = 5,
  K4A_COLOR_CONTROL_WHITEBALANCE = 6,
  K4A_COLOR_CONTROL_BACKLIGHT_COMPENSATION = 7,
  K4A_COLOR_CONTROL_GAIN = 8,
  K4A_COLOR_CONTROL_POWERLINE_FREQUENCY = 9,  // manual mode; value 1: 50 Hz, 2: 60 Hz
};
enum k4a_color_control_mode_t : std::int32_t {
  K4A_COLOR_CONTROL_MODE_AUTO = 0,
  K4A_COLOR_CONTROL_MODE_MANUAL = 1
};
enum k4a_calibration_type_t : std::int32_t {
  K4A_CALIBRATION_TYPE_UNKNOWN = -1,
  K4A_CALIBRATION_TYPE_DEPTH = 0,
  K4A_CALIBRATION_TYPE_COLOR = 1,
  K4A_CALIBRATION_TYPE_GYRO = 2,
  K4A_CALIBRATION_TYPE_ACCEL = 3,
  K4A_CALIBRATION_TYPE_NUM = 4,  // the size of k4a_calibration_t's extrinsics table
};
enum k4a_calibration_model_type_t : std::int32_t {
  K4A_CALIBRATION_LENS_DISTORTION_MODEL_UNKNOWN = 0,
  K4A_CALIBRATION_LENS_DISTORTION_MODEL_THETA = 1,
  K4A_CALIBRATION_LENS_DISTORTION_MODEL_POLYNOMIAL_3K = 2,
  K4A_CALIBRATION_LENS_DISTORTION_MODEL_RATIONAL_6KT = 3,
  K4A_CALIBRATION_LENS_DISTORTION_MODEL_BROWN_CONRADY = 4,
};

// What k4a_device_start_cameras starts (K4A_DEVICE_CONFIG_INIT_DISABLE_ALL: every field 0 / false).
struct k4a_device_configuration_t {
  k4a_image_format_t color_format;
  k4a_color_resolution_t color_resolution;
  k4a_depth_mode_t depth_mode;
  k4a_fps_t camera_fps;
  bool synchronized_images_only;  // captures only with both colour and depth
  std::int32_t depth_delay_off_color_usec;
  k4a_wired_sync_mode_t wired_sync_mode;
  std::uint32_t subordinate_delay_off_master_usec;  // subordinate only; 0 otherwise
  bool disable_streaming_indicator;
};

// Rotation row-major 3x3 and translation in mm: a point in the source camera to the target camera.
struct k4a_calibration_extrinsics_t {
  float rotation[9];
  float translation[3];
};

// The intrinsic parameters, by name or as an array (the union of k4atypes.h).
union k4a_calibration_intrinsic_parameters_t {
  struct param_t {
    float cx, cy, fx, fy;
    float k1, k2, k3, k4, k5, k6;
    float codx, cody;
    float p2, p1;  // the SDK's order: p2 before p1
    float metric_radius;
  } param;
  float v[15];
};

struct k4a_calibration_intrinsics_t {
  k4a_calibration_model_type_t type;
  unsigned int parameter_count;
  k4a_calibration_intrinsic_parameters_t parameters;
};

struct k4a_calibration_camera_t {
  k4a_calibration_extrinsics_t extrinsics;  // this camera from the depth camera
  k4a_calibration_intrinsics_t intrinsics;
  int resolution_width;
  int resolution_height;
  float metric_radius;
};

// k4a_device_get_calibration's result for one depth mode and colour resolution: pixel intrinsics of both
// cameras and the extrinsics between every pair of sensors (extrinsics[source][target]).
struct k4a_calibration_t {
  k4a_calibration_camera_t depth_camera_calibration;
  k4a_calibration_camera_t color_camera_calibration;
  k4a_calibration_extrinsics_t extrinsics[K4A_CALIBRATION_TYPE_NUM][K4A_CALIBRATION_TYPE_NUM];
  k4a_depth_mode_t depth_mode;
  k4a_color_resolution_t color_resolution;
};

union k4a_float3_t {
  struct xyz_t {
    float x, y, z;
  } xyz;
  float v[3];
};

union k4a_quaternion_t {
  struct wxyz_t {
    float w, x, y, z;
  } wxyz;
  float v[4];
};

// One IMU sample: accelerometer (m/s²) and gyroscope (rad/s) in the IMU's axes, timestamps on the device
// clock.
struct k4a_imu_sample_t {
  float temperature;  // °C
  k4a_float3_t acc_sample;
  std::uint64_t acc_timestamp_usec;
  k4a_float3_t gyro_sample;
  std::uint64_t gyro_timestamp_usec;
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

// The raw calibration blob (the JSON kinmocap parses, with a terminating NUL); size probe as for the serial.
using k4a_device_get_raw_calibration_fn = k4a_buffer_result_t (*)(k4a_device_t device_handle,
                                                                  std::uint8_t* data,
                                                                  std::size_t* data_size);
using k4a_device_get_calibration_fn = k4a_result_t (*)(k4a_device_t device_handle,
                                                       k4a_depth_mode_t depth_mode,
                                                       k4a_color_resolution_t color_resolution,
                                                       k4a_calibration_t* calibration);
using k4a_device_start_cameras_fn = k4a_result_t (*)(k4a_device_t device_handle,
                                                     const k4a_device_configuration_t* config);
using k4a_device_stop_cameras_fn = void (*)(k4a_device_t device_handle);
// Needs the cameras running.
using k4a_device_start_imu_fn = k4a_result_t (*)(k4a_device_t device_handle);
using k4a_device_stop_imu_fn = void (*)(k4a_device_t device_handle);
// timeout_in_ms: 0 polls, K4A_WAIT_INFINITE waits. The caller releases a capture it got.
using k4a_device_get_capture_fn = k4a_wait_result_t (*)(k4a_device_t device_handle,
                                                        k4a_capture_t* capture_handle,
                                                        std::int32_t timeout_in_ms);
using k4a_device_get_imu_sample_fn = k4a_wait_result_t (*)(k4a_device_t device_handle,
                                                           k4a_imu_sample_t* imu_sample,
                                                           std::int32_t timeout_in_ms);
using k4a_device_set_color_control_fn = k4a_result_t (*)(k4a_device_t device_handle,
                                                         k4a_color_control_command_t command,
                                                         k4a_color_control_mode_t mode,
                                                         std::int32_t value);
using k4a_capture_release_fn = void (*)(k4a_capture_t capture_handle);
// Null when the capture has no depth image; the caller releases an image it got.
using k4a_capture_get_depth_image_fn = k4a_image_t (*)(k4a_capture_t capture_handle);
using k4a_image_get_device_timestamp_usec_fn = std::uint64_t (*)(k4a_image_t image_handle);
using k4a_image_release_fn = void (*)(k4a_image_t image_handle);

// Captures and images made by the caller (offline tracking of recordings, kinmocap track). A capture holds a
// reference to each image set on it (k4a_capture_set_*_image; setting null removes one); a get returns a new
// reference, which the caller releases. k4a_image_create allocates a buffer of stride * height bytes
// (stride_bytes 0: the format's minimum for width_pixels, DEPTH16 / IR16 2 bytes per pixel).
using k4a_capture_create_fn = k4a_result_t (*)(k4a_capture_t* capture_handle);
using k4a_capture_get_ir_image_fn = k4a_image_t (*)(k4a_capture_t capture_handle);
using k4a_capture_get_color_image_fn = k4a_image_t (*)(k4a_capture_t capture_handle);
using k4a_capture_set_depth_image_fn = void (*)(k4a_capture_t capture_handle, k4a_image_t image_handle);
using k4a_capture_set_ir_image_fn = void (*)(k4a_capture_t capture_handle, k4a_image_t image_handle);
using k4a_capture_set_color_image_fn = void (*)(k4a_capture_t capture_handle, k4a_image_t image_handle);
using k4a_image_create_fn = k4a_result_t (*)(k4a_image_format_t format,
                                             int width_pixels,
                                             int height_pixels,
                                             int stride_bytes,
                                             k4a_image_t* image_handle);
// An image over the caller's memory (no copy): buffer_release_cb(buffer, context) is called when the
// image's last reference goes (the tracker may hold one after k4abt_tracker_enqueue_capture returns).
using k4a_memory_destroy_cb_t = void(void* buffer, void* context);
using k4a_image_create_from_buffer_fn = k4a_result_t (*)(k4a_image_format_t format,
                                                         int width_pixels,
                                                         int height_pixels,
                                                         int stride_bytes,
                                                         std::uint8_t* buffer,
                                                         std::size_t buffer_size,
                                                         k4a_memory_destroy_cb_t* buffer_release_cb,
                                                         void* buffer_release_cb_context,
                                                         k4a_image_t* image_handle);
using k4a_image_get_buffer_fn = std::uint8_t* (*)(k4a_image_t image_handle);
using k4a_image_get_size_fn = std::size_t (*)(k4a_image_t image_handle);
using k4a_image_get_format_fn = k4a_image_format_t (*)(k4a_image_t image_handle);
using k4a_image_get_width_pixels_fn = int (*)(k4a_image_t image_handle);
using k4a_image_get_height_pixels_fn = int (*)(k4a_image_t image_handle);
using k4a_image_get_stride_bytes_fn = int (*)(k4a_image_t image_handle);
using k4a_image_set_device_timestamp_usec_fn = void (*)(k4a_image_t image_handle,
                                                        std::uint64_t timestamp_usec);
// The calibration of a depth mode and colour resolution from a raw calibration blob (a recording's
// calibration.json attachment, with its terminating NUL counted in raw_calibration_size).
using k4a_calibration_get_from_raw_fn = k4a_result_t (*)(char* raw_calibration,
                                                         std::size_t raw_calibration_size,
                                                         k4a_depth_mode_t depth_mode,
                                                         k4a_color_resolution_t color_resolution,
                                                         k4a_calibration_t* calibration);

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
static_assert(sizeof(k4a_device_t) == sizeof(void*) && sizeof(k4a_capture_t) == sizeof(void*) &&
              sizeof(k4a_image_t) == sizeof(void*));
static_assert(sizeof(k4a_wait_result_t) == 4 && sizeof(k4a_wired_sync_mode_t) == 4 &&
              sizeof(k4a_depth_mode_t) == 4 && sizeof(k4a_color_resolution_t) == 4 &&
              sizeof(k4a_image_format_t) == 4 && sizeof(k4a_fps_t) == 4 &&
              sizeof(k4a_color_control_command_t) == 4 && sizeof(k4a_color_control_mode_t) == 4 &&
              sizeof(k4a_calibration_model_type_t) == 4);
static_assert(sizeof(k4a_device_configuration_t) == 36 && alignof(k4a_device_configuration_t) == 4);
static_assert(offsetof(k4a_device_configuration_t, color_format) == 0 &&
              offsetof(k4a_device_configuration_t, color_resolution) == 4 &&
              offsetof(k4a_device_configuration_t, depth_mode) == 8 &&
              offsetof(k4a_device_configuration_t, camera_fps) == 12 &&
              offsetof(k4a_device_configuration_t, synchronized_images_only) == 16 &&
              offsetof(k4a_device_configuration_t, depth_delay_off_color_usec) == 20 &&
              offsetof(k4a_device_configuration_t, wired_sync_mode) == 24 &&
              offsetof(k4a_device_configuration_t, subordinate_delay_off_master_usec) == 28 &&
              offsetof(k4a_device_configuration_t, disable_streaming_indicator) == 32);
static_assert(sizeof(k4a_calibration_extrinsics_t) == 48 &&
              offsetof(k4a_calibration_extrinsics_t, rotation) == 0 &&
              offsetof(k4a_calibration_extrinsics_t, translation) == 36);
static_assert(sizeof(k4a_calibration_intrinsic_parameters_t) == 60 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, cx) == 0 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, fy) == 12 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, k1) == 16 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, k6) == 36 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, codx) == 40 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, p2) == 48 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, p1) == 52 &&
              offsetof(k4a_calibration_intrinsic_parameters_t::param_t, metric_radius) == 56);
static_assert(sizeof(k4a_calibration_intrinsics_t) == 68 &&
              offsetof(k4a_calibration_intrinsics_t, type) == 0 &&
              offsetof(k4a_calibration_intrinsics_t, parameter_count) == 4 &&
              offsetof(k4a_calibration_intrinsics_t, parameters) == 8);
static_assert(sizeof(k4a_calibration_camera_t) == 128 &&
              offsetof(k4a_calibration_camera_t, extrinsics) == 0 &&
              offsetof(k4a_calibration_camera_t, intrinsics) == 48 &&
              offsetof(k4a_calibration_camera_t, resolution_width) == 116 &&
              offsetof(k4a_calibration_camera_t, resolution_height) == 120 &&
              offsetof(k4a_calibration_camera_t, metric_radius) == 124);
static_assert(sizeof(k4a_calibration_t) == 1032 &&
              offsetof(k4a_calibration_t, depth_camera_calibration) == 0 &&
              offsetof(k4a_calibration_t, color_camera_calibration) == 128 &&
              offsetof(k4a_calibration_t, extrinsics) == 256 &&
              offsetof(k4a_calibration_t, depth_mode) == 1024 &&
              offsetof(k4a_calibration_t, color_resolution) == 1028);
static_assert(sizeof(k4a_float3_t) == 12 && offsetof(k4a_float3_t::xyz_t, z) == 8);
static_assert(sizeof(k4a_quaternion_t) == 16 && offsetof(k4a_quaternion_t::wxyz_t, w) == 0 &&
              offsetof(k4a_quaternion_t::wxyz_t, z) == 12);
static_assert(sizeof(k4a_imu_sample_t) == 48 && alignof(k4a_imu_sample_t) == 8 &&
              offsetof(k4a_imu_sample_t, temperature) == 0 && offsetof(k4a_imu_sample_t, acc_sample) == 4 &&
              offsetof(k4a_imu_sample_t, acc_timestamp_usec) == 16 &&
              offsetof(k4a_imu_sample_t, gyro_sample) == 24 &&
              offsetof(k4a_imu_sample_t, gyro_timestamp_usec) == 40);
static_assert(sizeof(bool) == 1, "k4a_device_get_sync_jack takes C99 bool* (1 byte)");

}  // namespace kinmocap::k4a
