#include "kinmocap/pipeline/offline_tracking.h"

#include "kinmocap/io/mkv_reader.h"

#include <algorithm>
#include <set>

namespace kinmocap {
namespace {

Image16View ViewOf(const RecordingImage& image) {
  Image16View view;
  view.pixels = image.image.ptr<std::uint16_t>(0);
  view.width = image.image.cols;
  view.height = image.image.rows;
  view.stride_bytes = static_cast<int>(image.image.step[0]);
  view.device_timestamp = image.device_timestamp;
  view.owner = std::make_shared<const cv::Mat>(image.image);  // shares the pixels: no copy
  return view;
}

}  // namespace

StatusOr<TrackedRecording> TrackRecording(const std::filesystem::path& recording,
                                          std::shared_ptr<const K4abtLibrary> k4abt,
                                          const TrackRecordingOptions& options,
                                          const std::function<void(const TrackProgress&)>& progress) {
  options.Check();
  const auto started = std::chrono::steady_clock::now();
  MkvReaderOptions read;
  read.read_color = false;
  read.read_ir = options.use_ir;
  read.require_depth = true;
  read.require_calibration = true;
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(recording, read));
  const RecordingInfo& info = reader->info();
  const std::string name = recording.filename().string();
  KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<OfflineTracker> tracker,
                            OfflineTracker::Create(std::move(k4abt),
                                                   info.calibration_json,
                                                   info.depth_mode,
                                                   info.color_resolution,
                                                   options.tracker,
                                                   recording.string()));
  TrackedRecording tracked;
  tracked.stream.info = ToDeviceInfo(info);
  std::set<std::int64_t> enqueued_us;  // depth timestamps handed to the tracker, not yet returned
  std::vector<BodyFrame> results;
  TrackProgress report;
  report.recording = recording;
  report.recording_length = info.duration;
  std::optional<std::chrono::microseconds> first;
  auto last_report = std::chrono::steady_clock::now();
  // Moves the tracker's results into the stream, checking each against a capture handed over.
  const auto collect = [&]() -> Status {
    for (BodyFrame& frame : results) {
      const auto match = enqueued_us.find(frame.device_timestamp.count());
      if (match == enqueued_us.end()) {
        return InternalError(recording.string() + ": the body tracker returned a frame at device timestamp " +
                             std::to_string(frame.device_timestamp.count()) + " us, which no capture has");
      }
      enqueued_us.erase(enqueued_us.begin(), std::next(match));
      frame.device_index = 0;
      if (!frame.bodies.empty()) ++tracked.frames_with_bodies;
      tracked.stream.frames.push_back(std::move(frame));
    }
    results.clear();
    return Status::Ok();
  };
  for (;;) {
    KINMOCAP_ASSIGN_OR_RETURN(std::optional<Capture> capture, reader->NextCapture());
    if (!capture) break;
    ++tracked.captures;
    if (!capture->depth) {
      ++tracked.captures_without_depth;
      continue;
    }
    const Image16View depth = ViewOf(*capture->depth);
    std::optional<Image16View> ir;
    if (capture->ir) ir = ViewOf(*capture->ir);
    enqueued_us.insert(depth.device_timestamp.count());
    KINMOCAP_RETURN_IF_ERROR(tracker->Enqueue(depth, ir ? &*ir : nullptr, &results));
    KINMOCAP_RETURN_IF_ERROR(collect());
    if (!first) first = depth.device_timestamp;
    report.captures = tracked.captures;
    report.recording_time = depth.device_timestamp - *first;
    if (progress && std::chrono::steady_clock::now() - last_report >= std::chrono::seconds(1)) {
      last_report = std::chrono::steady_clock::now();
      progress(report);
    }
  }
  KINMOCAP_RETURN_IF_ERROR(tracker->Finish(&results));
  KINMOCAP_RETURN_IF_ERROR(collect());
  tracked.stream.info.notes.push_back("body tracking by kinmocap track of " + name + " (" +
                                      std::to_string(tracked.stream.frames.size()) + " body frames of " +
                                      std::to_string(tracked.captures) + " captures)");
  if (tracked.captures_without_depth > 0) {
    tracked.stream.info.notes.push_back(std::to_string(tracked.captures_without_depth) +
                                        " captures without a depth image were not tracked");
  }
  tracked.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  report.done = true;
  if (progress) progress(report);
  return tracked;
}

}  // namespace kinmocap
