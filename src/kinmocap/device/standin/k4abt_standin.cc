// A STAND-IN for the Azure Kinect Body Tracking SDK's libk4abt.so.1.1, written by kinmocap for its tests and
// for trying the live path without hardware: NOT Microsoft's library, and no neural network is behind it. It
// implements the C functions of device/k4abt_types.h and, like the real tracker, is linked against
// libk4a.so.1.4 (here kinmocap's stand-in libk4a, device/standin/k4a_standin.cc, reused by SONAME when
// already loaded).
//   k4abt_tracker_create          records its configuration (and the calibration's modes) to
//                                 $KINMOCAP_K4A_STANDIN_LOG, one line
//   k4abt_tracker_enqueue_capture accepts up to 3 captures not yet popped (the SDK's queue is that shallow);
//   when
//                                 full it waits up to the timeout and returns K4A_WAIT_RESULT_TIMEOUT
//   k4abt_tracker_pop_result      returns, tracker_latency_ms (the rig script's) after the capture was
//   enqueued
//                                 and in order, a body frame whose bodies are the script's bodies of that
//                                 capture, with the capture's device timestamp; results due during the
//                                 script's tracker stall come out only after it
//   k4abt_tracker_shutdown        enqueue fails from then on; pop returns what is left, then
//   K4A_WAIT_RESULT_FAILED
// It only tracks captures of the stand-in libk4a (others: K4A_WAIT_RESULT_FAILED). Built as libk4abt.so.1.1
// (the real SONAME) in build/standin/, never installed over an SDK (docs/live.md).
#include "kinmocap/device/k4abt_types.h"
#include "kinmocap/device/standin/standin_rig_format.h"

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <mutex>
#include <string>
#include <vector>

using namespace kinmocap::k4a;
using kinmocap::standin::Deadline;
using kinmocap::standin::NowUs;
using kinmocap::standin::StandinBody;
using kinmocap::standin::StandinCaptureScript;

#define KINMOCAP_STANDIN_EXPORT __attribute__((visibility("default")))

// From the stand-in libk4a (stand-in private).
extern "C" void kinmocap_standin_log(const char* line);
extern "C" int kinmocap_standin_capture_script(k4a_capture_t capture, StandinCaptureScript* out);

namespace {

constexpr std::size_t kQueueDepth = 3;

struct Result {
  std::uint64_t device_timestamp_us = 0;
  std::vector<StandinBody> bodies;
  std::int64_t ready_host_us = 0;
};

void WaitUntil(std::condition_variable& cv, std::unique_lock<std::mutex>& lock, std::int64_t until) {
  const std::int64_t wait_us = std::clamp<std::int64_t>(until - NowUs(), 0, 50000);
  cv.wait_for(lock, std::chrono::microseconds(wait_us));
}

}  // namespace

struct kinmocap::k4a::k4abt_tracker_s {
  std::mutex mutex;
  std::condition_variable changed;
  std::deque<Result> results;  // enqueued, not yet popped
  std::int64_t last_ready_host_us = 0;
  bool shut_down = false;
  float smoothing = 0.0f;
};
struct kinmocap::k4a::k4abt_frame_s {
  std::uint64_t device_timestamp_us = 0;
  std::vector<StandinBody> bodies;
};

extern "C" {

// Marks this library as kinmocap's stand-in (device/k4abt_library.h K4abtLibrary::is_standin).
KINMOCAP_STANDIN_EXPORT extern const char kinmocap_k4abt_standin_marker[] =
    "kinmocap stand-in for libk4abt 1.1: no tracker";

KINMOCAP_STANDIN_EXPORT k4a_result_t k4abt_tracker_create(const k4a_calibration_t* sensor_calibration,
                                                          k4abt_tracker_configuration_t config,
                                                          k4abt_tracker_t* tracker_handle) {
  if (sensor_calibration == nullptr || tracker_handle == nullptr) return K4A_RESULT_FAILED;
  const bool valid = config.sensor_orientation >= K4ABT_SENSOR_ORIENTATION_DEFAULT &&
                     config.sensor_orientation <= K4ABT_SENSOR_ORIENTATION_FLIP180 &&
                     config.processing_mode >= K4ABT_TRACKER_PROCESSING_MODE_GPU &&
                     config.processing_mode <= K4ABT_TRACKER_PROCESSING_MODE_GPU_TENSORRT &&
                     config.gpu_device_id >= 0 && sensor_calibration->depth_mode != K4A_DEPTH_MODE_OFF &&
                     sensor_calibration->depth_mode != K4A_DEPTH_MODE_PASSIVE_IR;
  const std::string line =
      "k4abt_tracker_create sensor_orientation=" + std::to_string(config.sensor_orientation) +
      " processing_mode=" + std::to_string(config.processing_mode) +
      " gpu_device_id=" + std::to_string(config.gpu_device_id) +
      " model_path=" + (config.model_path != nullptr ? config.model_path : "(default)") +
      " depth_mode=" + std::to_string(sensor_calibration->depth_mode) +
      " color_resolution=" + std::to_string(sensor_calibration->color_resolution) +
      " result=" + (valid ? "SUCCEEDED" : "FAILED");
  kinmocap_standin_log(line.c_str());
  if (!valid) return K4A_RESULT_FAILED;
  *tracker_handle = new k4abt_tracker_s();
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT void k4abt_tracker_destroy(k4abt_tracker_t tracker_handle) { delete tracker_handle; }

KINMOCAP_STANDIN_EXPORT void k4abt_tracker_set_temporal_smoothing(k4abt_tracker_t tracker_handle,
                                                                  float smoothing_factor) {
  if (tracker_handle == nullptr) return;
  std::lock_guard<std::mutex> lock(tracker_handle->mutex);
  tracker_handle->smoothing = std::clamp(smoothing_factor, 0.0f, 1.0f);
}

KINMOCAP_STANDIN_EXPORT k4a_wait_result_t k4abt_tracker_enqueue_capture(k4abt_tracker_t tracker_handle,
                                                                        k4a_capture_t sensor_capture_handle,
                                                                        std::int32_t timeout_in_ms) {
  StandinCaptureScript script{};
  if (tracker_handle == nullptr || kinmocap_standin_capture_script(sensor_capture_handle, &script) != 0) {
    return K4A_WAIT_RESULT_FAILED;
  }
  const std::int64_t deadline = Deadline(timeout_in_ms);
  std::unique_lock<std::mutex> lock(tracker_handle->mutex);
  while (!tracker_handle->shut_down && tracker_handle->results.size() >= kQueueDepth) {
    if (NowUs() >= deadline) return K4A_WAIT_RESULT_TIMEOUT;
    WaitUntil(tracker_handle->changed, lock, deadline);
  }
  if (tracker_handle->shut_down) return K4A_WAIT_RESULT_FAILED;
  Result result;
  result.device_timestamp_us = script.device_timestamp_us;
  result.bodies.assign(script.bodies, script.bodies + script.body_count);
  std::int64_t ready = NowUs() + static_cast<std::int64_t>(script.tracker_latency_ms * 1000.0);
  if (script.stall_end_host_us > script.stall_begin_host_us && ready >= script.stall_begin_host_us &&
      ready < script.stall_end_host_us) {
    ready = script.stall_end_host_us;
  }
  result.ready_host_us = std::max(ready, tracker_handle->last_ready_host_us);
  tracker_handle->last_ready_host_us = result.ready_host_us;
  tracker_handle->results.push_back(std::move(result));
  tracker_handle->changed.notify_all();
  return K4A_WAIT_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT k4a_wait_result_t k4abt_tracker_pop_result(k4abt_tracker_t tracker_handle,
                                                                   k4abt_frame_t* body_frame_handle,
                                                                   std::int32_t timeout_in_ms) {
  if (tracker_handle == nullptr || body_frame_handle == nullptr) return K4A_WAIT_RESULT_FAILED;
  const std::int64_t deadline = Deadline(timeout_in_ms);
  std::unique_lock<std::mutex> lock(tracker_handle->mutex);
  for (;;) {
    const std::int64_t now = NowUs();
    if (!tracker_handle->results.empty() && tracker_handle->results.front().ready_host_us <= now) {
      Result& front = tracker_handle->results.front();
      *body_frame_handle = new k4abt_frame_s{front.device_timestamp_us, std::move(front.bodies)};
      tracker_handle->results.pop_front();
      tracker_handle->changed.notify_all();
      return K4A_WAIT_RESULT_SUCCEEDED;
    }
    if (tracker_handle->shut_down && tracker_handle->results.empty()) return K4A_WAIT_RESULT_FAILED;
    if (now >= deadline) return K4A_WAIT_RESULT_TIMEOUT;
    const std::int64_t due =
        tracker_handle->results.empty() ? deadline : tracker_handle->results.front().ready_host_us;
    WaitUntil(tracker_handle->changed, lock, std::min(due, deadline));
  }
}

KINMOCAP_STANDIN_EXPORT void k4abt_tracker_shutdown(k4abt_tracker_t tracker_handle) {
  if (tracker_handle == nullptr) return;
  std::lock_guard<std::mutex> lock(tracker_handle->mutex);
  tracker_handle->shut_down = true;
  tracker_handle->changed.notify_all();
}

KINMOCAP_STANDIN_EXPORT void k4abt_frame_release(k4abt_frame_t body_frame_handle) {
  delete body_frame_handle;
}

KINMOCAP_STANDIN_EXPORT std::uint32_t k4abt_frame_get_num_bodies(k4abt_frame_t body_frame_handle) {
  return body_frame_handle == nullptr ? 0 : static_cast<std::uint32_t>(body_frame_handle->bodies.size());
}

KINMOCAP_STANDIN_EXPORT k4a_result_t k4abt_frame_get_body_skeleton(k4abt_frame_t body_frame_handle,
                                                                   std::uint32_t index,
                                                                   k4abt_skeleton_t* skeleton) {
  if (body_frame_handle == nullptr || skeleton == nullptr || index >= body_frame_handle->bodies.size()) {
    return K4A_RESULT_FAILED;
  }
  const StandinBody& body = body_frame_handle->bodies[index];
  for (int j = 0; j < K4ABT_JOINT_COUNT; ++j) {
    k4abt_joint_t& joint = skeleton->joints[j];
    const kinmocap::standin::StandinJoint& from = body.joints[j];
    joint.position.xyz = {from.position_mm[0], from.position_mm[1], from.position_mm[2]};
    joint.orientation.wxyz = {from.orientation_wxyz[0],
                              from.orientation_wxyz[1],
                              from.orientation_wxyz[2],
                              from.orientation_wxyz[3]};
    joint.confidence_level = static_cast<k4abt_joint_confidence_level_t>(from.confidence);
  }
  return K4A_RESULT_SUCCEEDED;
}

KINMOCAP_STANDIN_EXPORT std::uint32_t k4abt_frame_get_body_id(k4abt_frame_t body_frame_handle,
                                                              std::uint32_t index) {
  if (body_frame_handle == nullptr || index >= body_frame_handle->bodies.size()) return K4ABT_INVALID_BODY_ID;
  return body_frame_handle->bodies[index].id;
}

KINMOCAP_STANDIN_EXPORT std::uint64_t k4abt_frame_get_device_timestamp_usec(k4abt_frame_t body_frame_handle) {
  return body_frame_handle == nullptr ? 0 : body_frame_handle->device_timestamp_us;
}

}  // extern "C"
