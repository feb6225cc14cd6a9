// File: body_tracker.h
// -----------------------------------------------------------------------------
// The Azure Kinect Body Tracking SDK's tracker (k4abt 1.1, device/k4abt_types.h, loaded at run time by
// device/k4abt_library.h) as kinmocap uses it: the tracker's options (processing mode, model, sensor
// orientation, GPU), the conversions between kinmocap's types and the SDK's, and OfflineTracker, which runs
// the tracker on captures the caller builds from recorded depth and IR images — what the Azure Kinect
// Samples' offline_processor does (body-tracking-samples/offline_processor), used by `kinmocap track`.
//
// OfflineTracker follows the SDK's documented use of the queue: k4abt_tracker_enqueue_capture takes a new
// capture while the tracker's input queue has room (otherwise K4A_WAIT_RESULT_TIMEOUT), results come out of
// k4abt_tracker_pop_result in order, one per capture enqueued. Enqueue hands the capture over and, while the
// queue is full, pops results (so a GPU tracker is kept busy with several captures in flight); Finish pops
// every result still due. The captures are made with k4a_capture_create / k4a_image_create (DEPTH16 and
// IR16, the recording's sizes) and each image carries its recorded device timestamp, which the tracker's
// body frame reports (k4abt_frame_get_device_timestamp_usec). The calibration is the recording's raw
// calibration blob turned into k4a_calibration_t by the SDK itself (k4a_calibration_get_from_raw).
//
// Errors name the stream (name_for_errors), e.g.
//   "master.mkv: k4abt_tracker_create failed (processing mode gpu, GPU 0, model default; ...)",
//   "master.mkv: the body tracker returned no result for 10 s (timeout_ms)".
//
// Example:
//   OfflineTracker::Options options;  options.processing_mode = TrackerProcessingMode::kCpu;
//   KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<OfflineTracker> tracker,
//       OfflineTracker::Create(k4abt, info.calibration_json, info.depth_mode, info.color_resolution, options,
//                              "master.mkv"));
//   std::vector<BodyFrame> frames;
//   KINMOCAP_RETURN_IF_ERROR(tracker->Enqueue(depth_view, &ir_view, &frames));  // per capture
//   KINMOCAP_RETURN_IF_ERROR(tracker->Finish(&frames));
#pragma once

#include "kinmocap/camera/calibration.h"
#include "kinmocap/camera/device.h"
#include "kinmocap/device/k4abt_library.h"
#include "kinmocap/skeleton/body.h"
#include "kinmocap/util/status.h"

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace kinmocap {

// K4ABT_TRACKER_PROCESSING_MODE_GPU / _CPU / _GPU_CUDA / _GPU_TENSORRT.
enum class TrackerProcessingMode { kGpu, kCpu, kCuda, kTensorRt };
std::string_view TrackerProcessingModeName(TrackerProcessingMode mode);  // "gpu", "cpu", "cuda", "tensorrt"
std::optional<TrackerProcessingMode> TrackerProcessingModeFromName(
    std::string_view name);  // case-insensitive

// The body tracker's network: the SDK's default (full) model, or the lite one shipped beside it
// (kLiteModelFile), faster and less accurate.
enum class TrackerModel { kFull, kLite };
std::string_view TrackerModelName(TrackerModel model);  // "full", "lite"
std::optional<TrackerModel> TrackerModelFromName(std::string_view name);
inline constexpr char kLiteModelFile[] = "dnn_model_2_0_lite_op11.onnx";

// K4ABT_SENSOR_ORIENTATION_*: how the device is mounted.
enum class SensorOrientation { kDefault, kClockwise90, kCounterClockwise90, kFlip180 };
std::string_view SensorOrientationName(SensorOrientation orientation);  // "default", "clockwise90", ...
std::optional<SensorOrientation> SensorOrientationFromName(std::string_view name);  // case-insensitive

// The SDK's enums of kinmocap's modes.
k4a::k4a_depth_mode_t ToK4aDepthMode(DepthMode mode);
k4a::k4a_color_resolution_t ToK4aColorResolution(ColorResolution resolution);

// k4abt_tracker_configuration_t of the options; model_path points into `model_path` or kLiteModelFile (null:
// the SDK's default model), so `model_path` must outlive the result.
k4a::k4abt_tracker_configuration_t TrackerConfiguration(SensorOrientation orientation,
                                                        TrackerProcessingMode mode,
                                                        TrackerModel model,
                                                        int gpu_device_id,
                                                        const std::string& model_path);
// Why k4abt_tracker_create failed, for messages: "(processing mode gpu, GPU 0, model default; the GPU modes
// need CUDA / TensorRT and the model files beside libk4abt)".
std::string TrackerCreateHint(const k4a::k4abt_tracker_configuration_t& config, TrackerProcessingMode mode);

// The bodies of a tracker result (positions mm in the depth camera's frame, orientations, confidences).
std::vector<Body> BodiesOfResult(const K4abtApi& bt, k4a::k4abt_frame_t result);

// A 16-bit image (DEPTH16 in mm, or IR16), row-major, `stride_bytes` per row. With `owner` (whatever keeps
// the pixels alive, e.g. a cv::Mat) the SDK's image is made over these pixels without a copy
// (k4a_image_create_from_buffer; the tracker only reads them, and holds `owner` until it releases the
// image); without, the pixels are copied into an image the SDK allocates (k4a_image_create).
struct Image16View {
  const std::uint16_t* pixels = nullptr;
  int width = 0, height = 0;
  int stride_bytes = 0;
  std::chrono::microseconds device_timestamp{0};
  std::shared_ptr<const void> owner;
};

class OfflineTracker {
 public:
  struct Options {
    SensorOrientation sensor_orientation = SensorOrientation::kDefault;
    TrackerProcessingMode processing_mode = TrackerProcessingMode::kGpu;
    TrackerModel model = TrackerModel::kFull;
    int gpu_device_id = 0;   // >= 0
    std::string model_path;  // non-empty: this model file, whatever `model` says
    float temporal_smoothing =
        0.0f;  // k4abt_tracker_set_temporal_smoothing, [0, 1]; 0: none (the SDK's default)
    int result_timeout_ms = 10000;  // > 0: a tracker silent this long with captures in flight is an error
    void Check() const;             // throws std::invalid_argument naming the field
  };

  // The tracker of one device, from its raw calibration blob (the recording's calibration.json) and modes
  // (depth_mode must be a mode the tracker accepts: not OFF or PASSIVE_IR).
  static StatusOr<std::unique_ptr<OfflineTracker>> Create(std::shared_ptr<const K4abtLibrary> k4abt,
                                                          std::string_view raw_calibration_json,
                                                          DepthMode depth_mode,
                                                          ColorResolution color_resolution,
                                                          const Options& options,
                                                          std::string name_for_errors);
  ~OfflineTracker();  // k4abt_tracker_shutdown + k4abt_tracker_destroy
  OfflineTracker(const OfflineTracker&) = delete;
  OfflineTracker& operator=(const OfflineTracker&) = delete;

  // Hands one capture (depth required; ir may be null) to the tracker; while its queue is full, waits for
  // results and appends them to *out (device_index 0).
  Status Enqueue(const Image16View& depth, const Image16View* ir, std::vector<BodyFrame>* out);
  // Appends every result still due.
  Status Finish(std::vector<BodyFrame>* out);
  int in_flight() const { return in_flight_; }

 private:
  OfflineTracker() = default;
  StatusOr<k4a::k4a_image_t> MakeImage(k4a::k4a_image_format_t format, const Image16View& view) const;
  Status PopOne(std::int32_t timeout_ms, std::vector<BodyFrame>* out, bool* got);

  std::shared_ptr<const K4abtLibrary> k4abt_;
  Options options_;
  std::string name_;
  k4a::k4abt_tracker_t tracker_ = nullptr;
  int in_flight_ = 0;
};

}  // namespace kinmocap
