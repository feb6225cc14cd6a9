// File: k4arecord_library.h
// -----------------------------------------------------------------------------
// The Azure Kinect Sensor SDK 1.4's record library (libk4arecord.so.1.4, what
// k4arecorder writes its .mkv files with) opened with dlopen at run time, like the
// sensor SDK and the body tracker (device/k4a_library.h, device/k4abt_library.h).
// The C declarations are device/k4arecord_types.h. Used by `kinmocap capture
// --record-raw` (device/live_rig.h LiveRigOptions::record_raw_dir, docs/live.md).
//
// Which library: $KINMOCAP_K4ARECORD_LIBRARY when set (a path or a name), else
// "libk4arecord.so.1.4" through the dynamic loader's search.
//
// Order matters, as for the tracker: libk4arecord is linked against libk4a.so.1.4,
// which the loader resolves by its SONAME; loaded after K4aLibrary, it reuses that
// libk4a (the one $KINMOCAP_K4A_LIBRARY named), so that the device handles and
// captures kinmocap passes to k4a_record_* come from the library the recorder uses.
// Load therefore takes the loaded K4aLibrary and keeps it alive.
//
// Failures are one Status naming the library, the loader's message and the
// variable, e.g.
//   "cannot load the Azure Kinect record library 'libk4arecord.so.1.4': libk4arecord.so.1.4: cannot open
//    shared object file: No such file or directory (install the Sensor SDK 1.4's libk4arecord.so.1.4,
//    docs/live.md, or set KINMOCAP_K4ARECORD_LIBRARY to its path)"
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load());
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aRecordLibrary> record, K4aRecordLibrary::Load(k4a));
#pragma once

#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4arecord_types.h"
#include "kinmocap/util/status.h"

#include <memory>
#include <string>

namespace kinmocap {

inline constexpr char kK4aRecordLibraryName[] = "libk4arecord.so.1.4";
inline constexpr char kK4aRecordLibraryVariable[] = "KINMOCAP_K4ARECORD_LIBRARY";

struct K4aRecordApi {
  k4a::k4a_record_create_fn record_create = nullptr;
  k4a::k4a_record_add_tag_fn record_add_tag = nullptr;
  k4a::k4a_record_add_imu_track_fn record_add_imu_track = nullptr;
  k4a::k4a_record_write_header_fn record_write_header = nullptr;
  k4a::k4a_record_write_capture_fn record_write_capture = nullptr;
  k4a::k4a_record_write_imu_sample_fn record_write_imu_sample = nullptr;
  k4a::k4a_record_flush_fn record_flush = nullptr;
  k4a::k4a_record_close_fn record_close = nullptr;
};

class K4aRecordLibrary {
 public:
  // `k4a`: the sensor SDK, already loaded (see the top of this file); kept alive by this object.
  // `library`: a path or a name for dlopen; empty: $KINMOCAP_K4ARECORD_LIBRARY, else kK4aRecordLibraryName.
  static StatusOr<std::shared_ptr<const K4aRecordLibrary>> Load(std::shared_ptr<const K4aLibrary> k4a,
                                                                const std::string& library = "");
  ~K4aRecordLibrary();  // dlclose
  K4aRecordLibrary(const K4aRecordLibrary&) = delete;
  K4aRecordLibrary& operator=(const K4aRecordLibrary&) = delete;

  const K4aRecordApi& api() const { return api_; }
  const K4aLibrary& k4a() const { return *k4a_; }
  const std::string& name() const { return name_; }
  const std::string& path() const { return path_; }
  // True for kinmocap's own stand-in (device/standin: it exports kinmocap_k4arecord_standin_marker).
  bool is_standin() const { return standin_; }

 private:
  K4aRecordLibrary() = default;
  std::shared_ptr<const K4aLibrary> k4a_;
  void* handle_ = nullptr;
  K4aRecordApi api_;
  std::string name_, path_;
  bool standin_ = false;
};

}  // namespace kinmocap
