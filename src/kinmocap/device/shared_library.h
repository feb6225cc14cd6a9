// File: shared_library.h
// -----------------------------------------------------------------------------
// What K4aLibrary, K4abtLibrary and K4aRecordLibrary (device/k4a_library.h, k4abt_library.h,
// k4arecord_library.h) share to open a vendor SDK at run time: dlopen with one-line errors, dlsym into typed
// function pointers, the marker of kinmocap's stand-ins, and the file the loader found. Internal to the
// device module.
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(void* handle, OpenSharedLibrary(name, "the Azure Kinect Sensor SDK", hint));
//   KINMOCAP_RETURN_IF_ERROR(ResolveFunction(handle, "k4a_device_open", unusable, &api.device_open));
#pragma once

#include "kinmocap/util/status.h"

#include <string>
#include <type_traits>

namespace kinmocap::device_internal {

// What to dlopen: `library` when given, else $<variable> when set and non-empty, else `fallback`.
std::string LibraryName(const std::string& library, const char* variable, const char* fallback);

// dlopen(name, RTLD_NOW | RTLD_LOCAL); kNotFound "cannot load <what> '<name>': <loader's message><hint>".
StatusOr<void*> OpenSharedLibrary(const std::string& name, const std::string& what, const std::string& hint);

// dlsym; null when absent.
void* FindSymbol(void* handle, const char* symbol);

// The file that holds `address` (dladdr), else `fallback`.
std::string LoadedPath(const void* address, const std::string& fallback);

// *function = symbol; kFailedPrecondition "<unusable><symbol><hint>" when absent.
template <typename Function>
Status ResolveFunction(void* handle,
                       const char* symbol,
                       const std::string& unusable,
                       const std::string& hint,
                       Function* function) {
  static_assert(std::is_pointer_v<Function>);
  void* address = FindSymbol(handle, symbol);
  if (address == nullptr) return FailedPreconditionError(unusable + symbol + hint);
  *function = reinterpret_cast<Function>(address);
  return Status::Ok();
}

}  // namespace kinmocap::device_internal
