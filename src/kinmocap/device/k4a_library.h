// File: k4a_library.h
// -----------------------------------------------------------------------------
// The Azure Kinect Sensor SDK (or Orbbec's K4A wrapper for Femto Bolt / Mega,
// which provides the same libk4a interface and library name) opened with
// dlopen at run time, so that kinmocap builds, runs and tests without it
// (docs/live.md "Devices"). The C declarations are device/k4a_types.h.
//
// Which library: $KINMOCAP_K4A_LIBRARY when set (a path or a name), else
// "libk4a.so.1.4" through the dynamic loader's search (LD_LIBRARY_PATH, the
// ld.so cache: where the SDK's Debian / Ubuntu packages install it). The body
// tracker (libk4abt.so.1.1) loads libk4a.so.1.4 itself, so an override must be
// loaded by this class, by path, before the tracker is.
//
// Failures are one Status naming the library it looked for, the loader's
// message and the variable that overrides it, e.g.
//   "cannot load the Azure Kinect Sensor SDK 'libk4a.so.1.4': libk4a.so.1.4: cannot open shared object
//    file: No such file or directory (install the SDK, docs/live.md, or set KINMOCAP_K4A_LIBRARY to its
//    path)"
// and, for a library without a function kinmocap needs (another version), the function's name.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load());
//   const std::uint32_t count = k4a->api().device_get_installed_count();
#pragma once

#include "kinmocap/device/k4a_types.h"
#include "kinmocap/util/status.h"

#include <memory>
#include <string>

namespace kinmocap {

inline constexpr char kK4aLibraryName[] = "libk4a.so.1.4";
inline constexpr char kK4aLibraryVariable[] = "KINMOCAP_K4A_LIBRARY";

// The functions, resolved.
struct K4aApi {
  k4a::k4a_device_get_installed_count_fn device_get_installed_count = nullptr;
  k4a::k4a_device_open_fn device_open = nullptr;
  k4a::k4a_device_close_fn device_close = nullptr;
  k4a::k4a_device_get_serialnum_fn device_get_serialnum = nullptr;
  k4a::k4a_device_get_version_fn device_get_version = nullptr;
  k4a::k4a_device_get_sync_jack_fn device_get_sync_jack = nullptr;
  k4a::k4a_device_get_raw_calibration_fn device_get_raw_calibration = nullptr;
  k4a::k4a_device_get_calibration_fn device_get_calibration = nullptr;
  k4a::k4a_device_start_cameras_fn device_start_cameras = nullptr;
  k4a::k4a_device_stop_cameras_fn device_stop_cameras = nullptr;
  k4a::k4a_device_start_imu_fn device_start_imu = nullptr;
  k4a::k4a_device_stop_imu_fn device_stop_imu = nullptr;
  k4a::k4a_device_get_capture_fn device_get_capture = nullptr;
  k4a::k4a_device_get_imu_sample_fn device_get_imu_sample = nullptr;
  k4a::k4a_device_set_color_control_fn device_set_color_control = nullptr;
  k4a::k4a_capture_release_fn capture_release = nullptr;
  k4a::k4a_capture_get_depth_image_fn capture_get_depth_image = nullptr;
  k4a::k4a_image_get_device_timestamp_usec_fn image_get_device_timestamp_usec = nullptr;
  k4a::k4a_image_release_fn image_release = nullptr;
  k4a::k4a_capture_create_fn capture_create = nullptr;
  k4a::k4a_capture_get_ir_image_fn capture_get_ir_image = nullptr;
  k4a::k4a_capture_get_color_image_fn capture_get_color_image = nullptr;
  k4a::k4a_capture_set_depth_image_fn capture_set_depth_image = nullptr;
  k4a::k4a_capture_set_ir_image_fn capture_set_ir_image = nullptr;
  k4a::k4a_image_create_fn image_create = nullptr;
  k4a::k4a_image_create_from_buffer_fn image_create_from_buffer = nullptr;
  k4a::k4a_image_get_buffer_fn image_get_buffer = nullptr;
  k4a::k4a_image_get_size_fn image_get_size = nullptr;
  k4a::k4a_image_get_format_fn image_get_format = nullptr;
  k4a::k4a_image_get_width_pixels_fn image_get_width_pixels = nullptr;
  k4a::k4a_image_get_height_pixels_fn image_get_height_pixels = nullptr;
  k4a::k4a_image_get_stride_bytes_fn image_get_stride_bytes = nullptr;
  k4a::k4a_image_set_device_timestamp_usec_fn image_set_device_timestamp_usec = nullptr;
  k4a::k4a_calibration_get_from_raw_fn calibration_get_from_raw = nullptr;
};

class K4aLibrary {
 public:
  // `library`: a path or a name for dlopen; empty: $KINMOCAP_K4A_LIBRARY, else kK4aLibraryName.
  static StatusOr<std::shared_ptr<const K4aLibrary>> Load(const std::string& library = "");
  ~K4aLibrary();  // dlclose
  K4aLibrary(const K4aLibrary&) = delete;
  K4aLibrary& operator=(const K4aLibrary&) = delete;

  const K4aApi& api() const { return api_; }
  // What was opened: the name or path given to dlopen, and the file the loader found (dladdr).
  const std::string& name() const { return name_; }
  const std::string& path() const { return path_; }
  // True for kinmocap's own stand-in (device/standin: it exports kinmocap_k4a_standin_marker), so that no
  // output mistakes it for the SDK.
  bool is_standin() const { return standin_; }

 private:
  K4aLibrary() = default;
  void* handle_ = nullptr;
  K4aApi api_;
  std::string name_, path_;
  bool standin_ = false;
};

}  // namespace kinmocap
