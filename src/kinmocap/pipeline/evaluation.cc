#include "kinmocap/pipeline/evaluation.h"

#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/kinematics/joint_angles.h"

#include <cstdio>

namespace kinmocap {
namespace {

AngleSeries EmptyAngleSeries() {
  AngleSeries series;
  for (const JointAngleDefinition& definition : JointAngleDefinitions()) {
    series.names.push_back(std::string(1, definition.letter) + "_" + std::string(definition.name));
  }
  series.values_deg.resize(kNumJointAngles);
  return series;
}

void AppendAngles(AngleSeries* series, std::chrono::microseconds timestamp, const JointAngles& angles) {
  series->timestamps.push_back(timestamp);
  for (int a = 0; a < kNumJointAngles; ++a) series->values_deg[a].push_back(angles[a]);
}

std::string FormatMm(const std::optional<double>& value) {
  if (!value) return "-";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.1f", *value);
  return buffer;
}

nlohmann::ordered_json OptionalJson(const std::optional<double>& value) {
  return value ? nlohmann::ordered_json(*value) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json StatsJson(const PositionErrorStats& stats) {
  return {{"mpjpe_mm", OptionalJson(stats.mean_mm)},
          {"rms_mm", OptionalJson(stats.rms_mm)},
          {"max_mm", OptionalJson(stats.max_mm)},
          {"coverage", stats.coverage},
          {"joints_evaluated", stats.num_evaluated}};
}

}  // namespace

NamedPoses DevicePoses(std::string name,
                       const DeviceStream& stream,
                       int device,
                       const std::vector<SyncedSet>& sets,
                       const Rigid3d& master_color_from_device_depth) {
  NamedPoses out{std::move(name), {}, EmptyAngleSeries()};
  for (const SyncedSet& set : sets) {
    if (device >= set.num_devices() || !set.Has(device)) continue;
    const BodyFrame& frame = stream.frames[*set.frame_index[device]];
    const std::optional<std::size_t> body = SelectMostConfidentBody(frame.bodies, Confidence::kLow);
    if (!body) continue;
    out.poses.push_back(
        PoseSampleFromBody(frame.bodies[*body], master_color_from_device_depth, set.timestamp));
    AppendAngles(&out.angles, set.timestamp, ComputeJointAngles(frame.bodies[*body]));
  }
  return out;
}

NamedPoses FusedPoses(std::string name, const std::vector<FusedFrame>& frames) {
  NamedPoses out{std::move(name), {}, EmptyAngleSeries()};
  for (const FusedFrame& frame : frames) {
    if (frame.bodies.empty()) continue;
    out.poses.push_back(PoseSampleFromFused(frame.bodies.front(), frame.timestamp));
    AppendAngles(&out.angles, frame.timestamp, ComputeJointAngles(frame.bodies.front()));
  }
  return out;
}

std::vector<TruthPose> TruthPoses(const GroundTruth& truth, std::int64_t master_depth_delay_us) {
  std::vector<TruthPose> out;
  out.reserve(truth.samples.size());
  for (std::size_t i = 0; i < truth.samples.size(); ++i) {
    if (truth.samples[i].joints_in_world_mm.empty()) continue;
    const JointPositions joints = TrueJointsInMasterColor(truth, i, 0);
    TruthPose pose;
    pose.timestamp = truth.samples[i].master_timestamp - std::chrono::microseconds(master_depth_delay_us);
    for (int j = 0; j < kNumJoints; ++j) pose.position_mm[j] = joints[j].cast<float>();
    out.push_back(pose);
  }
  return out;
}

SessionEvaluation EvaluateSession(const EvaluationInputs& inputs, const EvaluationOptions& options) {
  options.Check();
  SessionEvaluation out;
  const GroundTruth& truth = *inputs.truth;
  const std::chrono::microseconds shift(inputs.master_depth_delay_us);
  for (const PhaseGroundTruth& phase : truth.phases) {
    out.phases.push_back({phase.name, phase.start - shift, phase.end - shift});
  }
  const std::vector<TruthPose> truth_poses = TruthPoses(truth, inputs.master_depth_delay_us);
  out.truth_samples = static_cast<std::int64_t>(truth_poses.size());

  AngleSeries truth_angles = EmptyAngleSeries();
  std::array<Confidence, kNumJoints> all_medium;
  all_medium.fill(Confidence::kMedium);
  for (const TruthPose& pose : truth_poses) {
    AppendAngles(
        &truth_angles, pose.timestamp, ComputeJointAngles(BodyFromPose(pose.position_mm, all_medium)));
  }

  for (const NamedPoses& source : inputs.sources) {
    SourceEvaluation evaluation;
    evaluation.name = source.name;
    evaluation.all = ComputeMpjpe(source.poses, truth_poses, options.mpjpe);
    evaluation.all.name = "all";
    evaluation.phases = ComputeMpjpePerPhase(source.poses, truth_poses, out.phases, options.mpjpe);
    evaluation.angles = ComputeAngleError(source.angles, truth_angles, options.angles);
    out.sources.push_back(std::move(evaluation));
  }

  if (inputs.calibration) out.calibration = EvaluateCalibration(*inputs.calibration, truth);
  return out;
}

std::vector<CalibrationEvaluation> EvaluateCalibration(const RigCalibration& calibration,
                                                       const GroundTruth& truth) {
  std::vector<CalibrationEvaluation> out;
  for (const DeviceExtrinsics& device : calibration.devices) {
    if (device.role == DeviceRole::kMaster) continue;
    for (const DeviceGroundTruth& true_device : truth.devices) {
      if (true_device.serial != device.serial) continue;
      out.push_back({device.serial,
                     ComputeExtrinsicError(device.master_depth_from_device_depth,
                                           true_device.master_depth_from_device_depth),
                     device.residual_rms_mm});
    }
  }
  return out;
}

std::string FormatEvaluationTable(const SessionEvaluation& evaluation) {
  std::string out;
  char buffer[256];
  std::snprintf(buffer, sizeof(buffer), "%-22s", "MPJPE mm (coverage)");
  out += buffer;
  for (const SourceEvaluation& source : evaluation.sources) {
    std::snprintf(buffer, sizeof(buffer), " %16s", source.name.c_str());
    out += buffer;
  }
  out += "\n";
  auto row = [&](const std::string& name, auto get) {
    std::snprintf(buffer, sizeof(buffer), "%-22s", name.c_str());
    out += buffer;
    for (const SourceEvaluation& source : evaluation.sources) {
      const MpjpeSummary& summary = get(source);
      const std::string cell = FormatMm(summary.overall.mean_mm) + " (" +
                               std::to_string(int(summary.overall.coverage * 100 + 0.5)) + "%)";
      std::snprintf(buffer, sizeof(buffer), " %16s", cell.c_str());
      out += buffer;
    }
    out += "\n";
  };
  for (std::size_t p = 0; p < evaluation.phases.size(); ++p) {
    row(evaluation.phases[p].name,
        [&](const SourceEvaluation& s) -> const MpjpeSummary& { return s.phases[p]; });
  }
  row("all", [](const SourceEvaluation& s) -> const MpjpeSummary& { return s.all; });
  std::snprintf(buffer, sizeof(buffer), "%-22s", "angle RMSE deg (A-L)");
  out += buffer;
  for (const SourceEvaluation& source : evaluation.sources) {
    std::snprintf(buffer, sizeof(buffer), " %16s", FormatMm(source.angles.overall.rmse_deg).c_str());
    out += buffer;
  }
  out += "\n";
  return out;
}

std::string FormatCalibrationTable(const SessionEvaluation& evaluation) {
  std::string out;
  char buffer[256];
  for (const CalibrationEvaluation& device : evaluation.calibration) {
    std::snprintf(buffer,
                  sizeof(buffer),
                  "  %-14s error %6.2f mm %6.3f deg   (joint residual RMS %.1f mm)\n",
                  device.serial.c_str(),
                  device.error.translation_mm,
                  device.error.rotation_deg,
                  device.residual_rms_mm);
    out += buffer;
  }
  return out;
}

nlohmann::ordered_json EvaluationToJson(const SessionEvaluation& evaluation) {
  nlohmann::ordered_json j;
  j["truth_samples"] = evaluation.truth_samples;
  nlohmann::ordered_json phases = nlohmann::ordered_json::array();
  for (const PhaseWindow& phase : evaluation.phases) {
    phases.push_back(
        {{"name", phase.name}, {"start_us", phase.start.count()}, {"end_us", phase.end.count()}});
  }
  j["phases"] = phases;
  nlohmann::ordered_json sources = nlohmann::ordered_json::array();
  for (const SourceEvaluation& source : evaluation.sources) {
    nlohmann::ordered_json s;
    s["name"] = source.name;
    s["all"] = StatsJson(source.all.overall);
    nlohmann::ordered_json per_phase = nlohmann::ordered_json::object();
    for (const MpjpeSummary& phase : source.phases) per_phase[phase.name] = StatsJson(phase.overall);
    s["phases"] = per_phase;
    nlohmann::ordered_json per_joint = nlohmann::ordered_json::object();
    for (JointId joint : AllJoints()) {
      per_joint[std::string(JointName(joint))] = OptionalJson(source.all.per_joint[Index(joint)].mean_mm);
    }
    s["per_joint_mpjpe_mm"] = per_joint;
    nlohmann::ordered_json angles = nlohmann::ordered_json::object();
    for (const AngleErrorStats& angle : source.angles.per_angle)
      angles[angle.name] = OptionalJson(angle.rmse_deg);
    s["angle_rmse_deg"] = angles;
    s["angle_rmse_deg_overall"] = OptionalJson(source.angles.overall.rmse_deg);
    sources.push_back(s);
  }
  j["sources"] = sources;
  nlohmann::ordered_json calibration = nlohmann::ordered_json::array();
  for (const CalibrationEvaluation& device : evaluation.calibration) {
    calibration.push_back({{"serial", device.serial},
                           {"translation_error_mm", device.error.translation_mm},
                           {"rotation_error_deg", device.error.rotation_deg},
                           {"residual_rms_mm", device.residual_rms_mm}});
  }
  j["calibration"] = calibration;
  return j;
}

}  // namespace kinmocap
