#include "kinmocap/device/k4a_library.h"

#include <cstdlib>
#include <dlfcn.h>
#include <type_traits>

namespace kinmocap {

StatusOr<std::shared_ptr<const K4aLibrary>> K4aLibrary::Load(const std::string& library) {
  std::string name = library;
  const char* variable = std::getenv(kK4aLibraryVariable);
  if (name.empty()) name = variable != nullptr && *variable != '\0' ? variable : kK4aLibraryName;
  const std::string hint =
      std::string(" (install the SDK, docs/live.md, or set ") + kK4aLibraryVariable + " to its path)";
  dlerror();
  void* handle = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = dlerror();
    return NotFoundError("cannot load the Azure Kinect Sensor SDK '" + name +
                         "': " + (why ? why : "not found") + hint);
  }
  std::shared_ptr<K4aLibrary> loaded(new K4aLibrary());
  loaded->handle_ = handle;
  loaded->name_ = name;
  const auto resolve = [&](const char* symbol, auto* function) -> Status {
    dlerror();
    void* address = dlsym(handle, symbol);
    if (address == nullptr) {
      return FailedPreconditionError(
          "'" + name + "' is not a usable Azure Kinect Sensor SDK 1.4: it has no " + symbol + hint);
    }
    *function = reinterpret_cast<std::remove_pointer_t<decltype(function)>>(address);
    return Status::Ok();
  };
  K4aApi& api = loaded->api_;
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_installed_count", &api.device_get_installed_count));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_open", &api.device_open));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_close", &api.device_close));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_serialnum", &api.device_get_serialnum));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_version", &api.device_get_version));
  KINMOCAP_RETURN_IF_ERROR(resolve("k4a_device_get_sync_jack", &api.device_get_sync_jack));
  loaded->standin_ = dlsym(handle, "kinmocap_k4a_standin_marker") != nullptr;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(api.device_open), &info) != 0 && info.dli_fname != nullptr) {
    loaded->path_ = info.dli_fname;
  } else {
    loaded->path_ = name;
  }
  return std::shared_ptr<const K4aLibrary>(std::move(loaded));
}

K4aLibrary::~K4aLibrary() {
  if (handle_ != nullptr) dlclose(handle_);
}

}  // namespace kinmocap
