#include "kinmocap/device/k4abt_library.h"

#include "kinmocap/device/shared_library.h"
#include "kinmocap/util/check.h"

#include <dlfcn.h>

namespace kinmocap {

StatusOr<std::shared_ptr<const K4abtLibrary>> K4abtLibrary::Load(std::shared_ptr<const K4aLibrary> k4a,
                                                                 const std::string& library) {
  THROW_CHECK(k4a != nullptr, "K4abtLibrary::Load needs the loaded sensor SDK (K4aLibrary::Load) first");
  const std::string name = device_internal::LibraryName(library, kK4abtLibraryVariable, kK4abtLibraryName);
  const std::string hint = std::string(" (install the Body Tracking SDK 1.1, ") + kK4abtLibraryName +
                           ", docs/live.md, or set " + kK4abtLibraryVariable + " to its path)";
  KINMOCAP_ASSIGN_OR_RETURN(
      void* handle, device_internal::OpenSharedLibrary(name, "the Azure Kinect Body Tracking SDK", hint));
  std::shared_ptr<K4abtLibrary> loaded(new K4abtLibrary());
  loaded->k4a_ = std::move(k4a);
  loaded->handle_ = handle;
  loaded->name_ = name;
  const std::string unusable =
      "'" + name + "' is not a usable Azure Kinect Body Tracking SDK 1.1: it has no ";
  const auto resolve = [&](const char* symbol, auto* function) {
    return device_internal::ResolveFunction(handle, symbol, unusable, hint, function);
  };
  K4abtApi& api = loaded->api_;
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_tracker_create", &api.tracker_create));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_tracker_destroy", &api.tracker_destroy));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_tracker_shutdown", &api.tracker_shutdown));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_tracker_enqueue_capture", &api.tracker_enqueue_capture));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_tracker_pop_result", &api.tracker_pop_result));
  KINMOCAP_RETURN_IF_ERROR(
      resolve("k4abt_tracker_set_temporal_smoothing", &api.tracker_set_temporal_smoothing));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_frame_get_num_bodies", &api.frame_get_num_bodies));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_frame_get_body_skeleton", &api.frame_get_body_skeleton));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_frame_get_body_id", &api.frame_get_body_id));
  KINMOCAP_RETURN_IF_ERROR(
      resolve("k4abt_frame_get_device_timestamp_usec", &api.frame_get_device_timestamp_usec));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4abt_frame_release", &api.frame_release));
  loaded->standin_ = device_internal::FindSymbol(handle, "kinmocap_k4abt_standin_marker") != nullptr;
  loaded->path_ = device_internal::LoadedPath(reinterpret_cast<const void*>(api.tracker_create), name);
  return std::shared_ptr<const K4abtLibrary>(std::move(loaded));
}

K4abtLibrary::~K4abtLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

}  // namespace kinmocap
