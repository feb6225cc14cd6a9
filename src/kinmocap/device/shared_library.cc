#include "kinmocap/device/shared_library.h"

#include <cstdlib>
#include <dlfcn.h>

namespace kinmocap::device_internal {

std::string LibraryName(const std::string& library, const char* variable, const char* fallback) {
  if (!library.empty()) return library;
  const char* value = std::getenv(variable);
  return value != nullptr && *value != '\0' ? value : fallback;
}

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
