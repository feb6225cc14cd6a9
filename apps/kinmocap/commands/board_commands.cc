#include "commands/board_commands.h"

#include "kinmocap/calib/board.h"
#include "kinmocap/calib/target_calibration.h"
#include "kinmocap/camera/calibration.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/image_folder.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/overlay_renderer.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/sim/board_renderer.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/sim/simulator.h"
#include "kinmocap/sync/timestamp_matcher.h"

#include "commands/command_util.h"

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <spdlog/spdlog.h>
#include <stdexcept>

namespace kinmocap {
namespace {

using internal::Clock;
using internal::Fixed;
using internal::Guard;
using internal::SecondsSince;
namespace fs = std::filesystem;

std::string Quote(const std::string& text) { return "'" + text + "'"; }

// A file-name-safe version of a device name.
std::string SafeName(const std::string& name) {
  std::string safe = name;
  for (char& c : safe) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.')) c = '_';
  }
  return safe.empty() ? "device" : safe;
}

// ---------------------------------------------------------------------------------------------
// Inputs of `calibrate --board`: per device a name, role, image size and (unless intrinsics are
// estimated) a factory calibration; the synchronized views behind a thread-safe loader.

struct BoardInputs {
  std::vector<std::string> names;
  std::vector<DeviceRole> roles;
  std::vector<std::optional<FactoryCalibration>> factories;
  std::vector<ImageSize> image_sizes;
  std::vector<std::string> sources;     // per device: the folder or recording, for the options file
  std::vector<std::string> view_names;  // per view: preview file stems
  ViewImageLoader load;
};

StatusOr<FactoryCalibration> ReadFactoryCalibration(const fs::path& path) {
  KINMOCAP_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  StatusOr<FactoryCalibration> calibration = ParseFactoryCalibrationJson(text);
  if (!calibration.ok()) {
    return Status(calibration.status().code(), path.string() + ": " + calibration.status().message());
  }
  return calibration;
}

// The Azure Kinect colour resolution of an image size, or nullopt.
std::optional<ColorResolution> ColorResolutionOfSize(ImageSize size) {
  for (ColorResolution resolution : {ColorResolution::k720p,
                                     ColorResolution::k1080p,
                                     ColorResolution::k1440p,
                                     ColorResolution::k1536p,
                                     ColorResolution::k2160p,
                                     ColorResolution::k3072p}) {
    const ImageSize s = ColorResolutionSize(resolution);
    if (s.width == size.width && s.height == size.height) return resolution;
  }
  return std::nullopt;
}

std::string SizeText(ImageSize size) {
  return std::to_string(size.width) + "x" + std::to_string(size.height);
}

// Two devices with the same name (serial) cannot be told apart in the calibration file.
Status CheckDistinctNames(const std::vector<std::string>& names, const std::vector<std::string>& sources) {
  for (std::size_t a = 0; a < names.size(); ++a) {
    for (std::size_t b = a + 1; b < names.size(); ++b) {
      if (names[a] == names[b]) {
        return InvalidArgumentError(Quote(sources[a]) + " and " + Quote(sources[b]) + " are both device " +
                                    Quote(names[a]) +
                                    " (the same serial): give each device's own input and "
                                    "calibration once");
      }
    }
  }
  return Status::Ok();
}

StatusOr<BoardInputs> LoadImageFolderInputs(const CalibrateBoardCommandOptions& command) {
  const int num_devices = static_cast<int>(command.image_folders.size());
  KINMOCAP_ASSIGN_OR_RETURN(ImageFolderSet set, ScanImageFolders(command.image_folders));
  BoardInputs inputs;
  for (int d = 0; d < num_devices; ++d) {
    const fs::path& folder = command.image_folders[d];
    std::string folder_name = folder.filename().string();
    if (folder_name.empty() || folder_name == ".") folder_name = folder.parent_path().filename().string();
    // The size of the folder's first image (in view order) stands for the device's resolution.
    std::optional<fs::path> first;
    for (const ImageFolderView& view : set.views) {
      if (view.paths[d]) {
        first = view.paths[d];
        break;
      }
    }
    if (!first) return NotFoundError("image folder " + Quote(folder.string()) + " holds no image");
    StatusOr<cv::Mat> image = ReadImage(*first);
    if (!image.ok()) {
      return Status(image.status().code(),
                    "image folder " + Quote(folder.string()) + ": " + image.status().message());
    }
    const ImageSize size{image->cols, image->rows};

    std::optional<FactoryCalibration> factory;
    if (!command.estimate_intrinsics) {
      fs::path calibration_path;
      if (!command.device_calibrations.empty()) {
        calibration_path = command.device_calibrations[d];
      } else {
        fs::path sibling = folder;
        if (sibling.filename().empty()) sibling = sibling.parent_path();
        sibling += ".calibration.json";
        if (fs::is_regular_file(sibling)) {
          calibration_path = sibling;
        } else if (fs::is_regular_file(folder / "calibration.json")) {
          calibration_path = folder / "calibration.json";
        } else {
          return InvalidArgumentError(
              "image folder " + Quote(folder.string()) +
              ": no factory calibration of its device: give --device-calibration (one "
              "calibration.json per folder, master first), put it at " +
              Quote(sibling.string()) + ", or use --estimate-intrinsics for non-Kinect cameras");
        }
      }
      KINMOCAP_ASSIGN_OR_RETURN(factory, ReadFactoryCalibration(calibration_path));
      if (!ColorResolutionOfSize(size)) {
        return InvalidArgumentError(
            "image folder " + Quote(folder.string()) + ": image " + Quote(first->string()) + " is " +
            SizeText(size) +
            ", which is no Azure Kinect colour resolution (1280x720, 1920x1080, 2560x1440, "
            "2048x1536, 3840x2160, 4096x3072); use --estimate-intrinsics for other cameras");
      }
      spdlog::info("device {}: factory calibration {}, {} images",
                   folder_name,
                   calibration_path.string(),
                   set.images_per_folder[d]);
    }
    inputs.names.push_back(factory && !factory->serial.empty() ? factory->serial : folder_name);
    inputs.roles.push_back(d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate);
    inputs.factories.push_back(factory);
    inputs.image_sizes.push_back(size);
    inputs.sources.push_back(folder.string());
  }
  KINMOCAP_RETURN_IF_ERROR(CheckDistinctNames(inputs.names, inputs.sources));
  for (const ImageFolderView& view : set.views) inputs.view_names.push_back(view.name);
  spdlog::info("{} synchronized views ({} matching)",
               set.views.size(),
               set.matching == ImageMatching::kName ? "file-name" : "timestamp");
  inputs.load = MakeImageFolderLoader(std::move(set));
  return inputs;
}

// Colour frames of synced recordings: every `stride`-th master frame starts a view; each other
// device contributes its frame nearest in time (device timestamp minus its subordinate delay)
// within a quarter of the frame period. Frames are kept in memory as grey images.
StatusOr<BoardInputs> LoadRecordingInputs(const CalibrateBoardCommandOptions& command) {
  MkvReaderOptions reader_options;
  reader_options.read_depth = false;
  reader_options.read_ir = false;
  std::vector<RecordingInfo> infos;
  for (const fs::path& path : command.recordings) {
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(path, reader_options));
    if (!reader->info().color_format) {
      return InvalidArgumentError(
          "recording " + Quote(path.string()) +
          " has no colour track: the board calibration needs colour frames (record with a "
          "colour mode, e.g. k4arecorder -c 720p)");
    }
    infos.push_back(reader->info());
  }
  KINMOCAP_ASSIGN_OR_RETURN(std::vector<int> order, CheckRecordingSetRoles(infos));

  BoardInputs inputs;
  const int num_devices = static_cast<int>(order.size());
  for (int d = 0; d < num_devices; ++d) {
    const RecordingInfo& info = infos[order[d]];
    std::optional<FactoryCalibration> factory;
    if (!command.estimate_intrinsics) {
      if (!command.device_calibrations.empty()) {
        KINMOCAP_ASSIGN_OR_RETURN(factory, ReadFactoryCalibration(command.device_calibrations[order[d]]));
      } else if (info.calibration) {
        factory = info.calibration;
      } else {
        const std::string what = info.calibration_error.empty()
                                     ? std::string("has no calibration.json attachment")
                                     : "has no usable factory calibration (" + info.calibration_error + ")";
        return InvalidArgumentError(
            "recording " + Quote(info.path) + " " + what +
            ": give --device-calibration (one per recording) or --estimate-intrinsics");
      }
      if (info.color_resolution == ColorResolution::kOff) {
        return InvalidArgumentError(
            "recording " + Quote(info.path) + ": colour track of unknown resolution " +
            std::to_string(info.color_track.width) + "x" + std::to_string(info.color_track.height));
      }
    }
    std::string name = info.serial;
    if (name.empty() && factory) name = factory->serial;
    if (name.empty()) name = fs::path(info.path).stem().string();
    inputs.names.push_back(name);
    inputs.roles.push_back(info.role);
    inputs.factories.push_back(factory);
    inputs.image_sizes.push_back(ImageSize{info.color_track.width, info.color_track.height});
    inputs.sources.push_back(info.path);
  }
  KINMOCAP_RETURN_IF_ERROR(CheckDistinctNames(inputs.names, inputs.sources));

  KINMOCAP_ASSIGN_OR_RETURN(RecordingSummary master_summary,
                            SummarizeRecording(infos[order[0]].path, reader_options));
  const std::int64_t master_frames = master_summary.color.count;
  const std::int64_t stride = std::max<std::int64_t>(
      1, (master_frames + command.max_recording_views - 1) / command.max_recording_views);

  struct Frames {
    std::vector<std::int64_t> timestamps_us;        // per view: the master's device timestamp
    std::vector<std::vector<cv::Mat>> images;       // [view][device]
    std::vector<std::vector<std::string>> sources;  // [view][device]
  };
  auto frames = std::make_shared<Frames>();
  for (int d = 0; d < num_devices; ++d) {
    const RecordingInfo& info = infos[order[d]];
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(info.path, reader_options));
    const std::int64_t delay_us =
        std::chrono::duration_cast<std::chrono::microseconds>(info.subordinate_delay_off_master).count();
    const std::int64_t period_us = info.frame_period.count() > 0 ? info.frame_period.count() : 33'333;
    const std::int64_t tolerance_us = period_us / 4;
    // Another device's frame goes to the nearest master view within a quarter period (a tie to the later
    // view); of its frames, the nearest to a view keeps it (sync/timestamp_matcher.h).
    std::optional<SlotAssigner<std::int64_t>> views;
    if (d > 0) views.emplace(frames->timestamps_us, tolerance_us, TimestampTie::kLast);
    std::int64_t index = 0, kept = 0;
    while (true) {
      KINMOCAP_ASSIGN_OR_RETURN(std::optional<Capture> capture, reader->NextCapture());
      if (!capture) break;
      if (!capture->color) continue;
      const RecordingImage& color = *capture->color;
      const std::string source = info.path + " frame " + std::to_string(color.frame_index);
      const std::int64_t timestamp_us = color.device_timestamp.count() - delay_us;
      if (d == 0) {
        if (index++ % stride != 0) continue;
        frames->timestamps_us.push_back(timestamp_us);
        frames->images.emplace_back(num_devices);
        frames->sources.emplace_back(num_devices);
        cv::cvtColor(color.image, frames->images.back()[0], cv::COLOR_BGR2GRAY);
        frames->sources.back()[0] = source;
        ++kept;
        continue;
      }
      const std::optional<std::size_t> view = views->Offer(timestamp_us);
      if (!view) continue;
      if (frames->images[*view][d].empty()) ++kept;
      cv::cvtColor(color.image, frames->images[*view][d], cv::COLOR_BGR2GRAY);
      frames->sources[*view][d] = source;
    }
    spdlog::info("device {}: {} colour frames in {} views from {}",
                 inputs.names[d],
                 kept,
                 frames->timestamps_us.size(),
                 info.path);
  }
  for (std::int64_t timestamp_us : frames->timestamps_us)
    inputs.view_names.push_back(std::to_string(timestamp_us));
  inputs.load = [frames](int view, int device) -> StatusOr<ViewImage> {
    return ViewImage{frames->images.at(view).at(device), frames->sources.at(view).at(device)};
  };
  return inputs;
}

nlohmann::ordered_json IntrinsicsJson(const std::string& name, const IntrinsicsCalibrationResult& r) {
  const CameraIntrinsics& in = r.intrinsics;
  return {{"camera", name},
          {"width", in.width},
          {"height", in.height},
          {"fx", in.fx},
          {"fy", in.fy},
          {"cx", in.cx},
          {"cy", in.cy},
          {"k", in.k},
          {"p1", in.p1},
          {"p2", in.p2},
          {"rms_px", r.rms_px},
          {"views_used", r.views_used},
          {"views_rejected", r.views_rejected}};
}

// Preview images: per device, every view in which the board was detected, with the detected
// corners and the board reprojected through the calibrated pose.
StatusOr<int> WritePreviews(OutputSet* outputs,
                            const BoardSpec& spec,
                            const BoardInputs& inputs,
                            const std::vector<CameraIntrinsics>& intrinsics,
                            const TargetCalibrationResult& result,
                            const BoardDetectionTable& table) {
  int written = 0;
  for (std::size_t d = 0; d < inputs.names.size(); ++d) {
    const fs::path device_dir = "device" + std::to_string(d) + "_" + SafeName(inputs.names[d]);
    for (std::size_t v = 0; v < table.size(); ++v) {
      const BoardDetection& detection = table[v][d];
      if (!detection.found) continue;
      KINMOCAP_ASSIGN_OR_RETURN(ViewImage image, inputs.load(static_cast<int>(v), static_cast<int>(d)));
      if (image.image.empty()) continue;
      std::vector<std::optional<Eigen::Vector2d>> reprojected;
      if (const std::optional<Rigid3d> pose =
              result.DeviceColorFromBoard(static_cast<int>(v), static_cast<int>(d))) {
        reprojected = ProjectBoardCorners(spec, intrinsics[d], *pose);
      }
      const cv::Mat drawing = DrawBoardDetection(image.image, detection, reprojected);
      const std::string stem =
          v < inputs.view_names.size() ? SafeName(inputs.view_names[v]) : std::to_string(v);
      KINMOCAP_RETURN_IF_ERROR(WriteOverlayPng(outputs->Staged(device_dir / (stem + ".png")), drawing));
      ++written;
    }
  }
  return written;
}

std::string PoseLine(const std::string& name, const Rigid3d& master_depth_from_device_depth) {
  const Eigen::Vector3d& t = master_depth_from_device_depth.translation_mm;
  const double angle_deg =
      2.0 * std::acos(std::min(1.0, std::abs(master_depth_from_device_depth.rotation.w()))) * 180.0 / M_PI;
  return "  device " + Quote(name) + " in the master depth frame: t = (" + Fixed(t.x(), 1) + ", " +
         Fixed(t.y(), 1) + ", " + Fixed(t.z(), 1) + ") mm, |t| = " + Fixed(t.norm(), 1) + " mm, rotation " +
         Fixed(angle_deg, 3) + " deg\n";
}

// ---------------------------------------------------------------------------------------------
// simulate-board

// Textures with the board's square edges and (ChArUco) marker cells on texel boundaries when
// possible, so the anti-aliased rendering has exact edges.
BoardTexture TextureFor(const BoardSpec& spec) {
  int texels_per_square = 60;
  if (spec.type == BoardType::kCharuco) {
    int bits = 5;
    int parsed = 0;
    if (std::sscanf(spec.dictionary.c_str(), "DICT_%dX", &parsed) == 1 && parsed > 0) {
      bits = parsed;
    } else if (spec.dictionary.find("APRILTAG_16") != std::string::npos) {
      bits = 4;
    } else if (spec.dictionary.find("APRILTAG_25") != std::string::npos) {
      bits = 5;
    } else if (spec.dictionary.find("APRILTAG_36") != std::string::npos) {
      bits = 6;
    }
    const auto near_integer = [](double x) { return std::abs(x - std::round(x)) < 1e-6; };
    texels_per_square = 120;  // fallback: fine enough that misaligned cells hardly matter
    for (int n = 60; n <= 600; ++n) {
      const double texels_per_mm = n / spec.square_mm;
      if (near_integer(spec.marker_mm * texels_per_mm / (bits + 2)) &&
          near_integer((spec.square_mm - spec.marker_mm) / 2.0 * texels_per_mm)) {
        texels_per_square = n;
        break;
      }
    }
  }
  const int squares = std::max(spec.columns, spec.rows) + 3;
  texels_per_square = std::max(4, std::min(texels_per_square, 16000 / squares));
  const BoardDrawing drawing = DrawBoard(spec, texels_per_square / spec.square_mm, spec.square_mm);
  return BoardTexture{drawing.image, drawing.pixels_per_mm, drawing.origin_px};
}

std::string DeviceFolderName(int index) { return index == 0 ? "master" : "sub" + std::to_string(index); }

}  // namespace

Status RunCalibrateBoardImpl(const CalibrateBoardCommandOptions& command, std::ostream& out) {
  KINMOCAP_ASSIGN_OR_RETURN(BoardSpec spec, ParseBoardSpec(command.board));
  if (command.image_folders.empty() == command.recordings.empty()) {
    return InvalidArgumentError(
        command.image_folders.empty()
            ? "calibrate --board: give the image folders (--images DIR...) or the recordings "
              "(RECORDING.mkv...), one per device"
            : "calibrate --board: give either --images or recordings, not both");
  }
  const std::size_t num_inputs = command.image_folders.size() + command.recordings.size();
  if (!command.device_calibrations.empty() && command.device_calibrations.size() != num_inputs) {
    return InvalidArgumentError(
        "--device-calibration: " + std::to_string(command.device_calibrations.size()) + " files for " +
        std::to_string(num_inputs) +
        " devices (give one per device, in the "
        "order of the inputs)");
  }
  if (command.estimate_intrinsics && !command.device_calibrations.empty()) {
    return InvalidArgumentError(
        "--estimate-intrinsics estimates the intrinsics: do not give --device-calibration too");
  }
  if (command.num_threads < 1) return InvalidArgumentError("--threads must be >= 1");
  if (command.max_recording_views < 1) return InvalidArgumentError("max_recording_views must be >= 1");
  if (command.out.empty()) return InvalidArgumentError("calibrate --board: --out is required");
  fs::path options_path = command.out;
  options_path.replace_extension(".options.json");
  std::vector<fs::path> input_paths = command.image_folders;
  for (const std::vector<fs::path>* list : {&command.recordings, &command.device_calibrations}) {
    input_paths.insert(input_paths.end(), list->begin(), list->end());
  }
  for (const fs::path& folder : command.image_folders)
    input_paths.push_back(folder.string() + ".calibration.json");
  input_paths.push_back(command.compare);
  for (const fs::path& output : {command.out, options_path}) {
    KINMOCAP_RETURN_IF_ERROR(CheckOutputPath(output, input_paths));
  }
  std::optional<RigCalibration> reference;
  if (!command.compare.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(reference, ReadRigCalibration(command.compare));
  }

  return Guard("calibrate --board", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    StatusOr<BoardInputs> loaded =
        command.image_folders.empty() ? LoadRecordingInputs(command) : LoadImageFolderInputs(command);
    if (!loaded.ok()) return loaded.status();
    const BoardInputs& inputs = *loaded;
    const int num_devices = static_cast<int>(inputs.names.size());
    const int num_views = static_cast<int>(inputs.view_names.size());

    BoardDetectorOptions detector_options;
    if (command.chessboard_detector == "classic") {
      detector_options.chessboard_detector = ChessboardDetectorKind::kClassic;
    } else if (command.chessboard_detector == "sector") {
      detector_options.chessboard_detector = ChessboardDetectorKind::kSectorBased;
    } else if (command.chessboard_detector != "auto") {
      return InvalidArgumentError("--chessboard-detector: unknown detector '" + command.chessboard_detector +
                                  "' (auto, classic, sector)");
    }
    const BoardDetector detector(spec, detector_options);
    TargetCalibrationOptions options;
    options.num_threads = command.num_threads;
    spdlog::info("detecting {} in {} views of {} devices on {} threads",
                 spec.ToString(),
                 num_views,
                 num_devices,
                 command.num_threads);

    TargetCalibrationResult result;
    BoardDetectionTable table;
    std::vector<CameraIntrinsics> intrinsics(num_devices);
    std::vector<IntrinsicsCalibrationResult> estimated;
    if (command.estimate_intrinsics) {
      std::vector<TargetCamera> cameras(num_devices);
      for (int d = 0; d < num_devices; ++d) {
        cameras[d].name = inputs.names[d];
        cameras[d].role = inputs.roles[d];
        cameras[d].intrinsics.width = inputs.image_sizes[d].width;  // fx = fy = 0: size check only
        cameras[d].intrinsics.height = inputs.image_sizes[d].height;
      }
      KINMOCAP_ASSIGN_OR_RETURN(
          table, DetectBoardsInViews(detector, cameras, num_views, inputs.load, command.num_threads));
      spdlog::info("estimating the intrinsics, then the rig");
      KINMOCAP_ASSIGN_OR_RETURN(
          result,
          CalibrateRigWithIntrinsics(spec, inputs.names, inputs.image_sizes, table, {}, options, &estimated));
      for (int d = 0; d < num_devices && d < static_cast<int>(estimated.size()); ++d) {
        intrinsics[d] = estimated[d].intrinsics;
      }
    } else {
      std::vector<TargetCamera> cameras(num_devices);
      for (int d = 0; d < num_devices; ++d) {
        const FactoryCalibration& factory = *inputs.factories[d];
        const std::optional<ColorResolution> resolution = ColorResolutionOfSize(inputs.image_sizes[d]);
        if (!resolution) {
          return InvalidArgumentError("device " + Quote(inputs.names[d]) + " (" + inputs.sources[d] +
                                      "): colour images of " + SizeText(inputs.image_sizes[d]) +
                                      " are no Azure Kinect colour resolution");
        }
        cameras[d].name = inputs.names[d];
        cameras[d].role = inputs.roles[d];
        cameras[d].intrinsics = factory.ColorIntrinsics(*resolution);
        cameras[d].color_from_depth = factory.color_from_depth;
        cameras[d].factory = factory;
        intrinsics[d] = cameras[d].intrinsics;
      }
      KINMOCAP_ASSIGN_OR_RETURN(
          result,
          CalibrateRigFromImages(detector, cameras, num_views, inputs.load, options, command.num_threads));
      table = result.detections;
    }
    spdlog::info("calibrated in {:.1f} s", SecondsSince(start));

    out << result.summary.Report();
    if (result.summary.Report().empty() || result.summary.Report().back() != '\n') out << "\n";
    for (std::size_t d = 0; d < estimated.size(); ++d) {
      const CameraIntrinsics& in = estimated[d].intrinsics;
      out << "  intrinsics " << Quote(inputs.names[d]) << ": fx " << Fixed(in.fx, 2) << " fy "
          << Fixed(in.fy, 2) << " cx " << Fixed(in.cx, 2) << " cy " << Fixed(in.cy, 2) << " k1 "
          << Fixed(in.k[0], 4) << " k2 " << Fixed(in.k[1], 4) << ", RMS " << Fixed(estimated[d].rms_px, 3)
          << " px over " << estimated[d].views_used << " views (" << estimated[d].views_rejected
          << " rejected)\n";
    }
    for (int d = 1; d < num_devices; ++d) {
      out << PoseLine(inputs.names[d], result.rig.devices[d].master_depth_from_device_depth);
    }

    const fs::path out_folder = command.out.has_parent_path() ? command.out.parent_path() : fs::path(".");
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(out_folder, input_paths));
    KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs.Staged(command.out.filename()), result.rig));
    nlohmann::ordered_json effective = {{"command", "calibrate"},
                                        {"board", spec.ToString()},
                                        {"inputs", command.image_folders.empty() ? "recordings" : "images"},
                                        {"sources", inputs.sources},
                                        {"devices", inputs.names},
                                        {"views", num_views},
                                        {"estimate_intrinsics", command.estimate_intrinsics},
                                        {"max_view_rms_px", options.max_view_rms_px},
                                        {"min_corners", options.min_corners},
                                        {"max_corner_error_px", options.max_corner_error_px},
                                        {"min_shared_views", options.min_shared_views},
                                        {"huber_loss_px", options.huber_loss_px}};
    if (!command.estimate_intrinsics) {
      std::vector<std::string> calibrations;
      for (std::size_t d = 0; d < command.device_calibrations.size(); ++d) {
        calibrations.push_back(command.device_calibrations[d].string());
      }
      effective["device_calibrations"] = calibrations;
    } else {
      nlohmann::ordered_json list = nlohmann::ordered_json::array();
      for (std::size_t d = 0; d < estimated.size(); ++d)
        list.push_back(IntrinsicsJson(inputs.names[d], estimated[d]));
      effective["estimated_intrinsics"] = list;
    }
    KINMOCAP_RETURN_IF_ERROR(
        WriteFileAtomically(outputs.Staged(options_path.filename()), effective.dump(2) + "\n"));

    if (!command.preview_dir.empty()) {
      // The previews are a unit of their own (another folder), replaced just before the calibration.
      spdlog::info("writing previews to {}", command.preview_dir.string());
      KINMOCAP_ASSIGN_OR_RETURN(OutputSet preview_outputs,
                                OutputSet::Begin(command.preview_dir, input_paths));
      KINMOCAP_ASSIGN_OR_RETURN(int previews,
                                WritePreviews(&preview_outputs, spec, inputs, intrinsics, result, table));
      KINMOCAP_RETURN_IF_ERROR(preview_outputs.Commit());
      out << "wrote " << previews << " preview images to " << command.preview_dir.string() << "\n";
    }
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    out << "wrote " << command.out.string() << " and " << options_path.string() << "\n";

    if (reference) {
      StatusOr<RigDisagreement> disagreement = CompareRigCalibrations(result.rig, *reference);
      if (!disagreement.ok()) {
        return Status(disagreement.status().code(),
                      "--compare " + Quote(command.compare.string()) + ": " +
                          disagreement.status().message() + " (" + command.out.string() + " was written)");
      }
      out << "disagreement with " << command.compare.string() << " (master_depth_from_device_depth):\n";
      for (const RigDisagreement::Device& device : disagreement->devices) {
        out << "  device " << Quote(device.serial) << ": " << Fixed(device.translation_mm, 3) << " mm, "
            << Fixed(device.rotation_deg, 4) << " deg\n";
      }
      out << "  worst: " << Fixed(disagreement->max_translation_mm, 3) << " mm, "
          << Fixed(disagreement->max_rotation_deg, 4) << " deg\n";
    }
    return Status::Ok();
  });
}

Status RunSimulateBoardImpl(const SimulateBoardCommandOptions& command, std::ostream& out) {
  KINMOCAP_ASSIGN_OR_RETURN(BoardSpec spec, ParseBoardSpec(command.board));
  KINMOCAP_ASSIGN_OR_RETURN(SimulatorOptions preset, PresetByName(command.preset));
  if (command.views < 1) return InvalidArgumentError("--views must be >= 1");
  if (command.num_threads < 1) return InvalidArgumentError("--threads must be >= 1");
  return Guard("simulate-board", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    const RigOptions& rig = preset.rig;
    rig.Check();
    const std::vector<SimulatedDevice> devices = BuildRig(rig, command.seed);
    const std::vector<BoardRenderCamera> cameras = ColorCamerasOfRig(devices, rig.color_resolution);

    // A ChArUco board may be partly out of view and occluded; a chessboard must be seen whole.
    const bool charuco = spec.type == BoardType::kCharuco;
    BoardMotionOptions motion;
    motion.centre_in_world = Eigen::Vector3d(rig.center_mm.x(), rig.center_mm.y(), rig.look_at_height_mm);
    motion.min_visible_fraction = charuco ? 0.6 : 1.0;
    motion.max_obliquity_deg = charuco ? 65.0 : 55.0;
    motion.random_seed = command.seed;
    spdlog::info(
        "placing {} board poses in the '{}' rig ({} devices)", command.views, command.preset, devices.size());
    KINMOCAP_ASSIGN_OR_RETURN(std::vector<Rigid3d> poses,
                              GenerateBoardPoses(cameras, spec.CornerPositions(), command.views, motion));

    BoardRendererOptions render_options;
    render_options.occlusion_probability = charuco ? 0.15 : 0.0;
    render_options.num_threads = command.num_threads;
    const BoardRenderer renderer(TextureFor(spec), cameras, render_options);
    BoardSequenceOptions sequence_options;
    sequence_options.start = std::chrono::microseconds(rig.device_clock_start_us);
    sequence_options.subordinate_delay = std::chrono::microseconds(rig.subordinate_delay_step_us);
    sequence_options.noise_seed = command.seed;
    sequence_options.num_threads = command.num_threads;
    spdlog::info("rendering {} images", poses.size() * devices.size());
    const BoardSequence sequence = RenderBoardSequence(renderer, poses, sequence_options);

    const fs::path& dir = command.out_dir;
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(dir, {}));
    RigCalibration truth;
    std::vector<fs::path> folders, calibrations;
    for (std::size_t d = 0; d < devices.size(); ++d) {
      const std::string name = DeviceFolderName(static_cast<int>(d));
      const fs::path folder = dir / name;
      for (std::size_t v = 0; v < poses.size(); ++v) {
        char file[32];
        std::snprintf(
            file, sizeof(file), "%012lld.png", static_cast<long long>(sequence.timestamps[d][v].count()));
        KINMOCAP_RETURN_IF_ERROR(
            WriteOverlayPng(outputs.Staged(fs::path(name) / file), sequence.images[d][v]));
      }
      const FactoryCalibration& factory = *devices[d].info.calibration;
      const fs::path calibration = dir / (name + ".calibration.json");
      KINMOCAP_RETURN_IF_ERROR(
          WriteFileAtomically(outputs.Staged(name + ".calibration.json"), FactoryCalibrationToJson(factory)));
      folders.push_back(folder);
      calibrations.push_back(calibration);

      DeviceExtrinsics extrinsics;
      extrinsics.serial = devices[d].info.serial;
      extrinsics.role = d == 0 ? DeviceRole::kMaster : DeviceRole::kSubordinate;
      extrinsics.master_depth_from_device_depth =
          devices[0].world_from_device_depth.Inverse() * devices[d].world_from_device_depth;
      extrinsics.method = d == 0 ? "identity" : "truth";
      truth.devices.push_back(extrinsics);
    }
    truth.master_color_from_master_depth = devices[0].info.calibration->color_from_depth;
    truth.master_factory = devices[0].info.calibration;
    const fs::path truth_path = dir / "truth_calibration.json";
    KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs.Staged("truth_calibration.json"), truth));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());

    // Per device: in how many views it sees (enough of) the board.
    const std::vector<Eigen::Vector3d> corners = spec.CornerPositions();
    out << "rendered " << spec.ToString() << " in " << poses.size() << " views of " << devices.size()
        << " devices ('" << command.preset << "' rig, seed " << command.seed << ") in "
        << Fixed(SecondsSince(start), 1) << " s:\n";
    for (std::size_t d = 0; d < devices.size(); ++d) {
      int visible = 0;
      for (const Rigid3d& world_from_board : poses) {
        const Rigid3d camera_from_board = cameras[d].world_from_camera.Inverse() * world_from_board;
        if (CountVisibleCorners(cameras[d].intrinsics, camera_from_board, corners) >=
            motion.min_visible_fraction * static_cast<double>(corners.size())) {
          ++visible;
        }
      }
      out << "  " << folders[d].string() << "/  device " << devices[d].info.serial << " ("
          << DeviceRoleName(truth.devices[d].role) << "), " << cameras[d].intrinsics.width << "x"
          << cameras[d].intrinsics.height << ", board in view in " << visible << " of " << poses.size()
          << " views; factory calibration " << calibrations[d].string() << "\n";
    }
    out << "  true rig calibration: " << truth_path.string() << "\n";
    out << "next:\n  kinmocap calibrate --board " << spec.ToString() << " --images";
    for (const fs::path& folder : folders) out << " " << folder.string();
    out << " --device-calibration";
    for (const fs::path& calibration : calibrations) out << " " << calibration.string();
    out << " --out " << (dir / "board_calibration.json").string() << " --compare " << truth_path.string()
        << "\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
