#include "kinmocap/device/shared_library.h"

#include <dlfcn.h>

namespace kinmocap::device_internal {

StatusOr<void*> OpenSharedLibrary(const std::string& name, const std::string& what, const std::string& hint) {
  dlerror();
  void* handle = dlopen(name.c_str(), RTLD_NOW | RTLD_LOCAL);
  if (handle == nullptr) {
    const char* why = dlerror();
    return NotFoundError("cannot load " + what + " '" + name + "': " + (why ? why : "not found") + hint);
  }
  return handle;
}

void* FindSymbol(void* handle, const char* symbol) {
  dlerror();
  return dlsym(handle, symbol);
}

std::string LoadedPath(const void* address, const std::string& fallback) {
  Dl_info info{};
  if (dladdr(address, &info) != 0 && info.dli_fname != nullptr) return info.dli_fname;
  return fallback;
}

}  // namespace kinmocap::device_internal
