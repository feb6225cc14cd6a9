#include "kinmocap/io/recording_summary.h"

#include "kinmocap/skeleton/rigid.h"

#include <array>
#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>

namespace kinmocap {
namespace {

using std::chrono::microseconds;
using std::chrono::nanoseconds;

// "<count> us".
std::string Micros(microseconds t) { return std::to_string(t.count()) + " us"; }

// `value` with `decimals` digits after the point (printf %.*f).
std::string FormatDouble(double value, int decimals) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, value);
  return buffer;
}

// Intrinsics as a JSON object (width, height, fx, fy, cx, cy, k, p1, p2, metric_radius).
nlohmann::ordered_json IntrinsicsJson(const CameraIntrinsics& k) {
  nlohmann::ordered_json j;
  j["width"] = k.width;
  j["height"] = k.height;
  j["fx"] = k.fx;
  j["fy"] = k.fy;
  j["cx"] = k.cx;
  j["cy"] = k.cy;
  j["k"] = k.k;
  j["p1"] = k.p1;
  j["p2"] = k.p2;
  j["metric_radius"] = k.metric_radius;
  return j;
}

// Intrinsics as one line of text.
std::string IntrinsicsText(const CameraIntrinsics& k) {
  return std::to_string(k.width) + "x" + std::to_string(k.height) + "  fx " + FormatDouble(k.fx, 3) +
         "  fy " + FormatDouble(k.fy, 3) + "  cx " + FormatDouble(k.cx, 3) + "  cy " + FormatDouble(k.cy, 3) +
         "  k1 " + FormatDouble(k.k[0], 5) + "  k2 " + FormatDouble(k.k[1], 5) + "  p1 " +
         FormatDouble(k.p1, 6) + "  p2 " + FormatDouble(k.p2, 6);
}

}  // namespace

std::string FormatRecordingSummary(const RecordingSummary& summary) {
  const RecordingInfo& info = summary.info;
  std::ostringstream out;
  auto us = [](nanoseconds t) {
    return std::to_string(std::chrono::duration_cast<microseconds>(t).count()) + " us";
  };
  out << "Recording:   " << info.path << " (" << info.file_size_bytes << " bytes)\n";
  out << "Device:      serial " << (info.serial.empty() ? "(unknown)" : info.serial) << ", "
      << DeviceRoleName(info.role) << "\n";
  out << "Delays:      depth " << us(info.depth_delay_off_color) << " off colour, subordinate "
      << us(info.subordinate_delay_off_master) << " off master\n";
  out << "Start:       " << us(info.start_offset) << " device time (K4A_START_OFFSET_NS "
      << info.start_offset.count() << ")\n";
  out << "Firmware:    colour " << (info.color_firmware_version.empty() ? "?" : info.color_firmware_version)
      << ", depth " << (info.depth_firmware_version.empty() ? "?" : info.depth_firmware_version) << "\n";
  out << "Modes:       colour ";
  if (info.color_format) {
    out << ColorFormatName(*info.color_format) << " " << ColorResolutionName(info.color_resolution) << " ("
        << info.color_track.width << "x" << info.color_track.height << ")";
  } else {
    out << "OFF";
  }
  out << ", depth " << DepthModeName(info.depth_mode) << ", IR "
      << (info.ir_mode.empty() ? "-" : info.ir_mode) << ", IMU "
      << (info.imu_mode.empty() ? (info.imu_track.present ? "ON" : "OFF") : info.imu_mode) << ", "
      << (info.fps > 0 ? FormatDouble(info.fps, 2) : std::string("?")) << " fps\n";
  out << "Duration:    " << Micros(info.duration) << " (Segment Info)\n";
  out << "Tracks:\n";
  const std::array<std::pair<const char*, const TrackSummary*>, 4> tracks{std::pair{"COLOR", &summary.color},
                                                                          std::pair{"DEPTH", &summary.depth},
                                                                          std::pair{"IR", &summary.ir},
                                                                          std::pair{"IMU", &summary.imu}};
  for (const auto& [name, track] : tracks) {
    char line[256];
    if (!track->present) {
      std::snprintf(line, sizeof(line), "  %-6s absent\n", name);
    } else {
      std::snprintf(line,
                    sizeof(line),
                    "  %-6s %-9s %7lld %-7s first %lld us, last %lld us\n",
                    name,
                    track->codec.c_str(),
                    static_cast<long long>(track->count),
                    track == &summary.imu ? "samples" : "frames",
                    static_cast<long long>(track->first_timestamp.count()),
                    static_cast<long long>(track->last_timestamp.count()));
    }
    out << line;
  }
  if (!info.custom_tracks.empty()) {
    out << "Custom:     ";
    for (const std::string& name : info.custom_tracks) out << " " << name;
    out << "\n";
  }
  if (info.calibration) {
    out << "Calibration: calibration.json (serial " << info.calibration->serial << ")\n";
    if (summary.depth_intrinsics) {
      out << "  depth " << DepthModeName(info.depth_mode) << ": " << IntrinsicsText(*summary.depth_intrinsics)
          << "\n";
    }
    if (summary.color_intrinsics) {
      out << "  colour " << ColorResolutionName(info.color_resolution) << ": "
          << IntrinsicsText(*summary.color_intrinsics) << "\n";
    }
    const Rigid3d& t = info.calibration->color_from_depth;
    out << "  color_from_depth: translation (" << FormatDouble(t.translation_mm.x(), 2) << ", "
        << FormatDouble(t.translation_mm.y(), 2) << ", " << FormatDouble(t.translation_mm.z(), 2)
        << ") mm, rotation " << FormatDouble(RotationDistanceDeg(t, Rigid3d::Identity()), 3) << " deg\n";
  } else {
    out << "Calibration: none" << (info.calibration_error.empty() ? "" : " (" + info.calibration_error + ")")
        << "\n";
  }
  for (const std::string& warning : summary.warnings) out << "Warning:     " << warning << "\n";
  return out.str();
}

std::string RecordingSummaryToJson(const RecordingSummary& summary) {
  const RecordingInfo& info = summary.info;
  auto us = [](nanoseconds t) { return std::chrono::duration_cast<microseconds>(t).count(); };
  nlohmann::ordered_json j;
  j["path"] = info.path;
  j["file_size_bytes"] = info.file_size_bytes;
  j["serial"] = info.serial;
  j["role"] = std::string(DeviceRoleName(info.role));
  j["depth_delay_off_color_us"] = us(info.depth_delay_off_color);
  j["subordinate_delay_off_master_us"] = us(info.subordinate_delay_off_master);
  j["start_offset_ns"] = info.start_offset.count();
  j["color_firmware_version"] = info.color_firmware_version;
  j["depth_firmware_version"] = info.depth_firmware_version;
  j["color_format"] =
      info.color_format ? std::string(ColorFormatName(*info.color_format)) : std::string("OFF");
  j["color_resolution"] = std::string(ColorResolutionName(info.color_resolution));
  j["color_mode"] = info.color_mode;
  j["depth_mode"] = std::string(DepthModeName(info.depth_mode));
  j["ir_mode"] = info.ir_mode;
  j["imu_mode"] = info.imu_mode;
  j["fps"] = info.fps;
  j["duration_us"] = info.duration.count();
  nlohmann::ordered_json tracks = nlohmann::ordered_json::object();
  const std::array<std::pair<const char*, const TrackSummary*>, 4> list{std::pair{"color", &summary.color},
                                                                        std::pair{"depth", &summary.depth},
                                                                        std::pair{"ir", &summary.ir},
                                                                        std::pair{"imu", &summary.imu}};
  for (const auto& [name, track] : list) {
    nlohmann::ordered_json t;
    t["present"] = track->present;
    if (track->present) {
      t["codec"] = track->codec;
      if (track != &summary.imu) {
        t["width"] = track->width;
        t["height"] = track->height;
      }
      t["count"] = track->count;
      t["first_timestamp_us"] = track->first_timestamp.count();
      t["last_timestamp_us"] = track->last_timestamp.count();
    }
    tracks[name] = t;
  }
  j["tracks"] = tracks;
  j["custom_tracks"] = info.custom_tracks;
  nlohmann::ordered_json tags = nlohmann::ordered_json::object();
  for (const auto& [key, value] : info.tags) tags[key] = value;
  j["tags"] = tags;
  nlohmann::ordered_json calibration = nullptr;
  if (info.calibration) {
    calibration = nlohmann::ordered_json::object();
    calibration["serial"] = info.calibration->serial;
    if (summary.depth_intrinsics) calibration["depth"] = IntrinsicsJson(*summary.depth_intrinsics);
    if (summary.color_intrinsics) calibration["color"] = IntrinsicsJson(*summary.color_intrinsics);
    const Rigid3d& t = info.calibration->color_from_depth;
    calibration["color_from_depth"] = {
        {"translation_mm", {t.translation_mm.x(), t.translation_mm.y(), t.translation_mm.z()}},
        {"rotation_wxyz", {t.rotation.w(), t.rotation.x(), t.rotation.y(), t.rotation.z()}}};
  }
  j["calibration"] = calibration;
  j["calibration_error"] = info.calibration_error.empty() ? nlohmann::ordered_json(nullptr)
                                                          : nlohmann::ordered_json(info.calibration_error);
  j["warnings"] = summary.warnings;
  return j.dump(2);
}

}  // namespace kinmocap
