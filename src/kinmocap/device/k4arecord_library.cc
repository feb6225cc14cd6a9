#include "kinmocap/device/k4arecord_library.h"

#include "kinmocap/device/shared_library.h"
#include "kinmocap/util/check.h"

#include <dlfcn.h>

namespace kinmocap {

StatusOr<std::shared_ptr<const K4aRecordLibrary>> K4aRecordLibrary::Load(
    std::shared_ptr<const K4aLibrary> k4a, const std::string& library) {
  THROW_CHECK(k4a != nullptr, "K4aRecordLibrary::Load needs the loaded sensor SDK (K4aLibrary::Load) first");
  const std::string name =
      device_internal::LibraryName(library, kK4aRecordLibraryVariable, kK4aRecordLibraryName);
  const std::string hint = std::string(" (install the Sensor SDK 1.4's ") + kK4aRecordLibraryName +
                           ", docs/live.md, or set " + kK4aRecordLibraryVariable + " to its path)";
  KINMOCAP_ASSIGN_OR_RETURN(
      void* handle, device_internal::OpenSharedLibrary(name, "the Azure Kinect record library", hint));
  std::shared_ptr<K4aRecordLibrary> loaded(new K4aRecordLibrary());
  loaded->k4a_ = std::move(k4a);
  loaded->handle_ = handle;
  loaded->name_ = name;
  const std::string unusable = "'" + name + "' is not a usable Azure Kinect record library 1.4: it has no ";
  const auto resolve = [&](const char* symbol, auto* function) {
    return device_internal::ResolveFunction(handle, symbol, unusable, hint, function);
  };
  K4aRecordApi& api = loaded->api_;
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_create", &api.record_create));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_add_tag", &api.record_add_tag));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_add_imu_track", &api.record_add_imu_track));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_write_header", &api.record_write_header));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_write_capture", &api.record_write_capture));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_write_imu_sample", &api.record_write_imu_sample));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_flush", &api.record_flush));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_record_close", &api.record_close));
  loaded->standin_ = device_internal::FindSymbol(handle, "kinmocap_k4arecord_standin_marker") != nullptr;
  loaded->path_ = device_internal::LoadedPath(reinterpret_cast<const void*>(api.record_create), name);
  return std::shared_ptr<const K4aRecordLibrary>(std::move(loaded));
}

K4aRecordLibrary::~K4aRecordLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

}  // namespace kinmocap
