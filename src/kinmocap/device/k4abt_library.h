// File: k4abt_library.h
// -----------------------------------------------------------------------------
// The Azure Kinect Body Tracking SDK 1.1 (libk4abt.so.1.1) opened with dlopen at
// run time, like the sensor SDK (device/k4a_library.h, docs/live.md). The C
// declarations are device/k4abt_types.h.
//
// Which library: $KINMOCAP_K4ABT_LIBRARY when set (a path or a name), else
// "libk4abt.so.1.1" through the dynamic loader's search.
//
// Order matters: libk4abt is linked against libk4a.so.1.4 and the loader resolves
// that dependency by its SONAME. A libk4a already loaded (by K4aLibrary, from any
// path) carries that SONAME, so the loader reuses it instead of searching again:
// the tracker and kinmocap then share one libk4a, the one $KINMOCAP_K4A_LIBRARY
// named. Had libk4abt been loaded first, it would have pulled in whatever
// libk4a.so.1.4 the search finds (or failed), and kinmocap's own capture handles
// would come from a different library than the tracker's. Load therefore takes
// the loaded K4aLibrary and keeps it alive as long as the tracker library.
//
// Failures are one Status naming the library, the loader's message and the
// variable, e.g.
//   "cannot load the Azure Kinect Body Tracking SDK 'libk4abt.so.1.1': libk4abt.so.1.1: cannot open shared
//    object file: No such file or directory (install the Body Tracking SDK 1.1, libk4abt.so.1.1,
//    docs/live.md, or set KINMOCAP_K4ABT_LIBRARY to its path)"
//
// Example:
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4aLibrary> k4a, K4aLibrary::Load());
//   KINMOCAP_ASSIGN_OR_RETURN(std::shared_ptr<const K4abtLibrary> k4abt, K4abtLibrary::Load(k4a));
#pragma once

#include "kinmocap/device/k4a_library.h"
#include "kinmocap/device/k4abt_types.h"
#include "kinmocap/util/status.h"

#include <memory>
#include <string>

namespace kinmocap {

inline constexpr char kK4abtLibraryName[] = "libk4abt.so.1.1";
inline constexpr char kK4abtLibraryVariable[] = "KINMOCAP_K4ABT_LIBRARY";

struct K4abtApi {
  k4a::k4abt_tracker_create_fn tracker_create = nullptr;
  k4a::k4abt_tracker_destroy_fn tracker_destroy = nullptr;
  k4a::k4abt_tracker_shutdown_fn tracker_shutdown = nullptr;
  k4a::k4abt_tracker_enqueue_capture_fn tracker_enqueue_capture = nullptr;
  k4a::k4abt_tracker_pop_result_fn tracker_pop_result = nullptr;
  k4a::k4abt_tracker_set_temporal_smoothing_fn tracker_set_temporal_smoothing = nullptr;
  k4a::k4abt_frame_get_num_bodies_fn frame_get_num_bodies = nullptr;
  k4a::k4abt_frame_get_body_skeleton_fn frame_get_body_skeleton = nullptr;
  k4a::k4abt_frame_get_body_id_fn frame_get_body_id = nullptr;
  k4a::k4abt_frame_get_device_timestamp_usec_fn frame_get_device_timestamp_usec = nullptr;
  k4a::k4abt_frame_release_fn frame_release = nullptr;
};

class K4abtLibrary {
 public:
  // `k4a`: the sensor SDK, already loaded (see the top of this file); kept alive by this object.
  // `library`: a path or a name for dlopen; empty: $KINMOCAP_K4ABT_LIBRARY, else kK4abtLibraryName.
  static StatusOr<std::shared_ptr<const K4abtLibrary>> Load(std::shared_ptr<const K4aLibrary> k4a,
                                                            const std::string& library = "");
  ~K4abtLibrary();  // dlclose
  K4abtLibrary(const K4abtLibrary&) = delete;
  K4abtLibrary& operator=(const K4abtLibrary&) = delete;

  const K4abtApi& api() const { return api_; }
  const K4aLibrary& k4a() const { return *k4a_; }
  const std::string& name() const { return name_; }
  const std::string& path() const { return path_; }
  // True for kinmocap's own stand-in (device/standin: it exports kinmocap_k4abt_standin_marker).
  bool is_standin() const { return standin_; }

 private:
  K4abtLibrary() = default;
  std::shared_ptr<const K4aLibrary> k4a_;
  void* handle_ = nullptr;
  K4abtApi api_;
  std::string name_, path_;
  bool standin_ = false;
};

}  // namespace kinmocap
