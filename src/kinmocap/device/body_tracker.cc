#include "kinmocap/device/body_tracker.h"

#include "kinmocap/util/check.h"

#include <algorithm>
#include <cctype>
#include <cstring>

namespace kinmocap {
namespace {

std::string Lower(std::string_view text) {
  std::string lower(text);
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower;
}

k4a::k4abt_tracker_processing_mode_t ToK4a(TrackerProcessingMode mode) {
  switch (mode) {
    case TrackerProcessingMode::kGpu:
      return k4a::K4ABT_TRACKER_PROCESSING_MODE_GPU;
    case TrackerProcessingMode::kCpu:
      return k4a::K4ABT_TRACKER_PROCESSING_MODE_CPU;
    case TrackerProcessingMode::kCuda:
      return k4a::K4ABT_TRACKER_PROCESSING_MODE_GPU_CUDA;
    case TrackerProcessingMode::kTensorRt:
      return k4a::K4ABT_TRACKER_PROCESSING_MODE_GPU_TENSORRT;
  }
  return k4a::K4ABT_TRACKER_PROCESSING_MODE_GPU;
}

}  // namespace

std::string_view TrackerProcessingModeName(TrackerProcessingMode mode) {
  switch (mode) {
    case TrackerProcessingMode::kGpu:
      return "gpu";
    case TrackerProcessingMode::kCpu:
      return "cpu";
    case TrackerProcessingMode::kCuda:
      return "cuda";
    case TrackerProcessingMode::kTensorRt:
      return "tensorrt";
  }
  return "gpu";
}
std::optional<TrackerProcessingMode> TrackerProcessingModeFromName(std::string_view name) {
  for (TrackerProcessingMode mode : {TrackerProcessingMode::kGpu,
                                     TrackerProcessingMode::kCpu,
                                     TrackerProcessingMode::kCuda,
                                     TrackerProcessingMode::kTensorRt}) {
    if (Lower(name) == TrackerProcessingModeName(mode)) return mode;
  }
  return std::nullopt;
}

std::string_view TrackerModelName(TrackerModel model) {
  return model == TrackerModel::kFull ? "full" : "lite";
}
std::optional<TrackerModel> TrackerModelFromName(std::string_view name) {
  const std::string lower = Lower(name);
  if (lower == "full") return TrackerModel::kFull;
  if (lower == "lite") return TrackerModel::kLite;
  return std::nullopt;
}

std::string_view SensorOrientationName(SensorOrientation orientation) {
  switch (orientation) {
    case SensorOrientation::kDefault:
      return "default";
    case SensorOrientation::kClockwise90:
      return "clockwise90";
    case SensorOrientation::kCounterClockwise90:
      return "counterclockwise90";
    case SensorOrientation::kFlip180:
      return "flip180";
  }
  return "default";
}
std::optional<SensorOrientation> SensorOrientationFromName(std::string_view name) {
  const std::string lower = Lower(name);
  for (SensorOrientation orientation : {SensorOrientation::kDefault,
                                        SensorOrientation::kClockwise90,
                                        SensorOrientation::kCounterClockwise90,
                                        SensorOrientation::kFlip180}) {
    if (lower == SensorOrientationName(orientation)) return orientation;
  }
  return std::nullopt;
}

k4a::k4a_depth_mode_t ToK4aDepthMode(DepthMode mode) {
  switch (mode) {
    case DepthMode::kOff:
      return k4a::K4A_DEPTH_MODE_OFF;
    case DepthMode::kNfov2x2Binned:
      return k4a::K4A_DEPTH_MODE_NFOV_2X2BINNED;
    case DepthMode::kNfovUnbinned:
      return k4a::K4A_DEPTH_MODE_NFOV_UNBINNED;
    case DepthMode::kWfov2x2Binned:
      return k4a::K4A_DEPTH_MODE_WFOV_2X2BINNED;
    case DepthMode::kWfovUnbinned:
      return k4a::K4A_DEPTH_MODE_WFOV_UNBINNED;
    case DepthMode::kPassiveIr:
      return k4a::K4A_DEPTH_MODE_PASSIVE_IR;
  }
  return k4a::K4A_DEPTH_MODE_OFF;
}

k4a::k4a_color_resolution_t ToK4aColorResolution(ColorResolution resolution) {
  switch (resolution) {
    case ColorResolution::kOff:
      return k4a::K4A_COLOR_RESOLUTION_OFF;
    case ColorResolution::k720p:
      return k4a::K4A_COLOR_RESOLUTION_720P;
    case ColorResolution::k1080p:
      return k4a::K4A_COLOR_RESOLUTION_1080P;
    case ColorResolution::k1440p:
      return k4a::K4A_COLOR_RESOLUTION_1440P;
    case ColorResolution::k1536p:
      return k4a::K4A_COLOR_RESOLUTION_1536P;
    case ColorResolution::k2160p:
      return k4a::K4A_COLOR_RESOLUTION_2160P;
    case ColorResolution::k3072p:
      return k4a::K4A_COLOR_RESOLUTION_3072P;
  }
  return k4a::K4A_COLOR_RESOLUTION_OFF;
}

k4a::k4abt_tracker_configuration_t TrackerConfiguration(SensorOrientation orientation,
                                                        TrackerProcessingMode mode,
                                                        TrackerModel model,
                                                        int gpu_device_id,
                                                        const std::string& model_path) {
  k4a::k4abt_tracker_configuration_t config{};
  config.sensor_orientation = static_cast<k4a::k4abt_sensor_orientation_t>(orientation);
  config.processing_mode = ToK4a(mode);
  config.gpu_device_id = gpu_device_id;
  config.model_path = !model_path.empty()            ? model_path.c_str()
                      : model == TrackerModel::kLite ? kLiteModelFile
                                                     : nullptr;
  return config;
}

std::string TrackerCreateHint(const k4a::k4abt_tracker_configuration_t& config, TrackerProcessingMode mode) {
  return "(processing mode " + std::string(TrackerProcessingModeName(mode)) + ", GPU " +
         std::to_string(config.gpu_device_id) + ", model " +
         (config.model_path ? std::string(config.model_path) : std::string("default")) +
         "; the GPU modes need CUDA / TensorRT and the model files beside libk4abt)";
}

std::vector<Body> BodiesOfResult(const K4abtApi& bt, k4a::k4abt_frame_t result) {
  std::vector<Body> bodies;
  const std::uint32_t count = bt.frame_get_num_bodies(result);
  for (std::uint32_t b = 0; b < count; ++b) {
    k4a::k4abt_skeleton_t skeleton{};
    if (bt.frame_get_body_skeleton(result, b, &skeleton) != k4a::K4A_RESULT_SUCCEEDED) continue;
    Body& body = bodies.emplace_back();
    body.id = bt.frame_get_body_id(result, b);
    for (int j = 0; j < kNumJoints; ++j) {
      const k4a::k4abt_joint_t& from = skeleton.joints[j];
      Joint& joint = body.joints[static_cast<std::size_t>(j)];
      joint.position_mm = {from.position.xyz.x, from.position.xyz.y, from.position.xyz.z};
      joint.orientation = Eigen::Quaternionf(
          from.orientation.wxyz.w, from.orientation.wxyz.x, from.orientation.wxyz.y, from.orientation.wxyz.z);
      joint.confidence = static_cast<Confidence>(std::clamp<int>(from.confidence_level, 0, 3));
    }
  }
  return bodies;
}

void OfflineTracker::Options::Check() const {
  THROW_CHECK_GE(gpu_device_id, 0, "gpu_device_id must not be negative");
  THROW_CHECK(temporal_smoothing >= 0.0f && temporal_smoothing <= 1.0f,
              "temporal_smoothing must be in [0, 1]");
  THROW_CHECK_GT(result_timeout_ms, 0, "result_timeout_ms must be positive");
}

StatusOr<std::unique_ptr<OfflineTracker>> OfflineTracker::Create(std::shared_ptr<const K4abtLibrary> k4abt,
                                                                 std::string_view raw_calibration_json,
                                                                 DepthMode depth_mode,
                                                                 ColorResolution color_resolution,
                                                                 const Options& options,
                                                                 std::string name_for_errors) {
  options.Check();
  if (depth_mode == DepthMode::kOff || depth_mode == DepthMode::kPassiveIr) {
    return FailedPreconditionError(name_for_errors + ": the body tracker needs depth, the depth mode is " +
                                   std::string(DepthModeName(depth_mode)));
  }
  if (raw_calibration_json.empty()) {
    return FailedPreconditionError(name_for_errors +
                                   ": no raw calibration (the body tracker needs the device's)");
  }
  const K4aApi& api = k4abt->k4a().api();
  // The SDK takes a mutable, NUL-terminated blob.
  std::vector<char> raw(raw_calibration_json.begin(), raw_calibration_json.end());
  raw.push_back('\0');
  k4a::k4a_calibration_t calibration{};
  if (api.calibration_get_from_raw(raw.data(),
                                   raw.size(),
                                   ToK4aDepthMode(depth_mode),
                                   ToK4aColorResolution(color_resolution),
                                   &calibration) != k4a::K4A_RESULT_SUCCEEDED) {
    return InvalidArgumentError(name_for_errors +
                                ": k4a_calibration_get_from_raw rejected the calibration (" +
                                std::to_string(raw_calibration_json.size()) + " bytes, depth " +
                                std::string(DepthModeName(depth_mode)) + ")");
  }
  std::unique_ptr<OfflineTracker> tracker(new OfflineTracker());
  tracker->k4abt_ = std::move(k4abt);
  tracker->options_ = options;
  tracker->name_ = std::move(name_for_errors);
  const K4abtApi& bt = tracker->k4abt_->api();
  const k4a::k4abt_tracker_configuration_t config = TrackerConfiguration(options.sensor_orientation,
                                                                         options.processing_mode,
                                                                         options.model,
                                                                         options.gpu_device_id,
                                                                         tracker->options_.model_path);
  if (bt.tracker_create(&calibration, config, &tracker->tracker_) != k4a::K4A_RESULT_SUCCEEDED) {
    tracker->tracker_ = nullptr;
    return FailedPreconditionError(tracker->name_ + ": k4abt_tracker_create failed " +
                                   TrackerCreateHint(config, options.processing_mode));
  }
  bt.tracker_set_temporal_smoothing(tracker->tracker_, options.temporal_smoothing);
  return tracker;
}

OfflineTracker::~OfflineTracker() {
  if (tracker_ == nullptr) return;
  const K4abtApi& bt = k4abt_->api();
  bt.tracker_shutdown(tracker_);
  bt.tracker_destroy(tracker_);
}

StatusOr<k4a::k4a_image_t> OfflineTracker::MakeImage(k4a::k4a_image_format_t format,
                                                     const Image16View& view) const {
  const K4aApi& api = k4abt_->k4a().api();
  if (view.pixels == nullptr || view.width <= 0 || view.height <= 0 || view.stride_bytes < 2 * view.width) {
    return InvalidArgumentError(name_ + ": an image of " + std::to_string(view.width) + " x " +
                                std::to_string(view.height) + " pixels cannot be tracked");
  }
  k4a::k4a_image_t image = nullptr;
  if (view.owner != nullptr) {
    // No copy: the image keeps a reference to the owner until its last release.
    auto* keep = new std::shared_ptr<const void>(view.owner);
    const auto release = [](void*, void* context) {
      delete static_cast<std::shared_ptr<const void>*>(context);
    };
    const std::size_t bytes =
        static_cast<std::size_t>(view.stride_bytes) * static_cast<std::size_t>(view.height);
    if (api.image_create_from_buffer(
            format,
            view.width,
            view.height,
            view.stride_bytes,
            const_cast<std::uint8_t*>(reinterpret_cast<const std::uint8_t*>(view.pixels)),
            bytes,
            release,
            keep,
            &image) != k4a::K4A_RESULT_SUCCEEDED) {
      delete keep;
      return InternalError(name_ + ": k4a_image_create_from_buffer failed for a " +
                           std::to_string(view.width) + " x " + std::to_string(view.height) + " image");
    }
    api.image_set_device_timestamp_usec(image, static_cast<std::uint64_t>(view.device_timestamp.count()));
    return image;
  }
  if (api.image_create(format, view.width, view.height, 2 * view.width, &image) !=
      k4a::K4A_RESULT_SUCCEEDED) {
    return InternalError(name_ + ": k4a_image_create failed for a " + std::to_string(view.width) + " x " +
                         std::to_string(view.height) + " image");
  }
  std::uint8_t* buffer = api.image_get_buffer(image);
  const int stride = api.image_get_stride_bytes(image);
  if (buffer == nullptr || stride < 2 * view.width ||
      api.image_get_size(image) < static_cast<std::size_t>(stride) * static_cast<std::size_t>(view.height)) {
    api.image_release(image);
    return InternalError(name_ + ": k4a_image_create gave an image without room for its pixels");
  }
  const auto* from = reinterpret_cast<const std::uint8_t*>(view.pixels);
  for (int y = 0; y < view.height; ++y) {
    std::memcpy(buffer + static_cast<std::size_t>(y) * static_cast<std::size_t>(stride),
                from + static_cast<std::size_t>(y) * static_cast<std::size_t>(view.stride_bytes),
                static_cast<std::size_t>(2 * view.width));
  }
  api.image_set_device_timestamp_usec(image, static_cast<std::uint64_t>(view.device_timestamp.count()));
  return image;
}

Status OfflineTracker::PopOne(std::int32_t timeout_ms, std::vector<BodyFrame>* out, bool* got) {
  const K4abtApi& bt = k4abt_->api();
  k4a::k4abt_frame_t result = nullptr;
  *got = false;
  const k4a::k4a_wait_result_t wait = bt.tracker_pop_result(tracker_, &result, timeout_ms);
  if (wait == k4a::K4A_WAIT_RESULT_TIMEOUT) return Status::Ok();
  if (wait != k4a::K4A_WAIT_RESULT_SUCCEEDED) {
    return InternalError(name_ + ": k4abt_tracker_pop_result failed with " + std::to_string(in_flight_) +
                         " captures in flight");
  }
  BodyFrame& frame = out->emplace_back();
  frame.device_timestamp =
      std::chrono::microseconds(static_cast<std::int64_t>(bt.frame_get_device_timestamp_usec(result)));
  frame.bodies = BodiesOfResult(bt, result);
  bt.frame_release(result);
  --in_flight_;
  *got = true;
  return Status::Ok();
}

Status OfflineTracker::Enqueue(const Image16View& depth, const Image16View* ir, std::vector<BodyFrame>* out) {
  const K4aApi& api = k4abt_->k4a().api();
  const K4abtApi& bt = k4abt_->api();
  k4a::k4a_capture_t capture = nullptr;
  if (api.capture_create(&capture) != k4a::K4A_RESULT_SUCCEEDED) {
    return InternalError(name_ + ": k4a_capture_create failed");
  }
  const auto release = [&] { api.capture_release(capture); };
  for (const auto& [format, view] :
       {std::pair{k4a::K4A_IMAGE_FORMAT_DEPTH16, &depth}, std::pair{k4a::K4A_IMAGE_FORMAT_IR16, ir}}) {
    if (view == nullptr) continue;
    StatusOr<k4a::k4a_image_t> image = MakeImage(format, *view);
    if (!image.ok()) {
      release();
      return image.status();
    }
    if (format == k4a::K4A_IMAGE_FORMAT_DEPTH16) {
      api.capture_set_depth_image(capture, *image);
    } else {
      api.capture_set_ir_image(capture, *image);
    }
    api.image_release(*image);  // the capture holds its own reference
  }
  const auto waited_since = std::chrono::steady_clock::now();
  for (;;) {
    const k4a::k4a_wait_result_t wait = bt.tracker_enqueue_capture(tracker_, capture, 0);
    if (wait == k4a::K4A_WAIT_RESULT_SUCCEEDED) break;
    if (wait == k4a::K4A_WAIT_RESULT_FAILED) {
      release();
      return InternalError(name_ + ": k4abt_tracker_enqueue_capture failed at device timestamp " +
                           std::to_string(depth.device_timestamp.count()) + " us");
    }
    // The queue is full: wait for a result (the tracker then has room).
    bool got = false;
    if (Status status = PopOne(50, out, &got); !status.ok()) {
      release();
      return status;
    }
    if (got) continue;
    if (std::chrono::steady_clock::now() - waited_since >
        std::chrono::milliseconds(options_.result_timeout_ms)) {
      release();
      return UnavailableError(name_ + ": the body tracker took no capture and returned no result for " +
                              std::to_string(options_.result_timeout_ms / 1000) + " s (stalled GPU?)");
    }
  }
  release();  // the tracker holds its own reference
  ++in_flight_;
  return Status::Ok();
}

Status OfflineTracker::Finish(std::vector<BodyFrame>* out) {
  auto waited_since = std::chrono::steady_clock::now();
  while (in_flight_ > 0) {
    bool got = false;
    KINMOCAP_RETURN_IF_ERROR(PopOne(50, out, &got));
    if (got) {
      waited_since = std::chrono::steady_clock::now();
    } else if (std::chrono::steady_clock::now() - waited_since >
               std::chrono::milliseconds(options_.result_timeout_ms)) {
      return UnavailableError(name_ + ": the body tracker returned no result for " +
                              std::to_string(options_.result_timeout_ms / 1000) + " s with " +
                              std::to_string(in_flight_) + " captures in flight (stalled GPU?)");
    }
  }
  return Status::Ok();
}

}  // namespace kinmocap
