#include "kinmocap/device/k4a_library.h"

#include "kinmocap/device/shared_library.h"

#include <dlfcn.h>

namespace kinmocap {

StatusOr<std::shared_ptr<const K4aLibrary>> K4aLibrary::Load(const std::string& library) {
  const std::string name = device_internal::LibraryName(library, kK4aLibraryVariable, kK4aLibraryName);
  const std::string hint =
      std::string(" (install the SDK, docs/live.md, or set ") + kK4aLibraryVariable + " to its path)";
  KINMOCAP_ASSIGN_OR_RETURN(void* handle,
                            device_internal::OpenSharedLibrary(name, "the Azure Kinect Sensor SDK", hint));
  std::shared_ptr<K4aLibrary> loaded(new K4aLibrary());
  loaded->handle_ = handle;
  loaded->name_ = name;
  const std::string unusable = "'" + name + "' is not a usable Azure Kinect Sensor SDK 1.4: it has no ";
  const auto resolve = [&](const char* symbol, auto* function) {
    return device_internal::ResolveFunction(handle, symbol, unusable, hint, function);
  };
  K4aApi& api = loaded->api_;
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_installed_count", &api.device_get_installed_count));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_open", &api.device_open));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_close", &api.device_close));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_serialnum", &api.device_get_serialnum));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_version", &api.device_get_version));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_sync_jack", &api.device_get_sync_jack));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_raw_calibration", &api.device_get_raw_calibration));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_calibration", &api.device_get_calibration));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_start_cameras", &api.device_start_cameras));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_stop_cameras", &api.device_stop_cameras));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_start_imu", &api.device_start_imu));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_stop_imu", &api.device_stop_imu));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_capture", &api.device_get_capture));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_imu_sample", &api.device_get_imu_sample));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_set_color_control", &api.device_set_color_control));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_release", &api.capture_release));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_get_depth_image", &api.capture_get_depth_image));
  KINMOCAP_RETURN_IF_ERROR(
      resolve("k4a_image_get_device_timestamp_usec", &api.image_get_device_timestamp_usec));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_release", &api.image_release));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_create", &api.capture_create));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_get_ir_image", &api.capture_get_ir_image));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_get_color_image", &api.capture_get_color_image));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_set_depth_image", &api.capture_set_depth_image));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_capture_set_ir_image", &api.capture_set_ir_image));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_create", &api.image_create));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_create_from_buffer", &api.image_create_from_buffer));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_buffer", &api.image_get_buffer));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_size", &api.image_get_size));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_format", &api.image_get_format));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_width_pixels", &api.image_get_width_pixels));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_height_pixels", &api.image_get_height_pixels));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_image_get_stride_bytes", &api.image_get_stride_bytes));
  KINMOCAP_RETURN_IF_ERROR(
      resolve("k4a_image_set_device_timestamp_usec", &api.image_set_device_timestamp_usec));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_calibration_get_from_raw", &api.calibration_get_from_raw));
  loaded->standin_ = device_internal::FindSymbol(handle, "kinmocap_k4a_standin_marker") != nullptr;
  loaded->path_ = device_internal::LoadedPath(reinterpret_cast<const void*>(api.device_open), name);
  return std::shared_ptr<const K4aLibrary>(std::move(loaded));
}

K4aLibrary::~K4aLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

}  // namespace kinmocap
