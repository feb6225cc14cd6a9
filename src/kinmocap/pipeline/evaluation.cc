#include "kinmocap/pipeline/evaluation.h"

#include "kinmocap/fusion/body_selection.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/ground_truth_file.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/util/check.h"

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

// The truth's angles: those of its joints, every joint MEDIUM.
JointAngles TruthAngles(const TruthPose& pose) {
  std::array<Confidence, kNumJoints> all_medium;
  all_medium.fill(Confidence::kMedium);
  return ComputeJointAngles(BodyFromPose(pose.position_mm, all_medium));
}

// One angle sample of a source, for the angle matcher.
struct AngleSample {
  std::chrono::microseconds timestamp{0};
  std::vector<std::optional<double>> values_deg;  // angle order
};

std::vector<std::optional<double>> AngleValues(const JointAngles& angles) {
  return std::vector<std::optional<double>>(angles.begin(), angles.end());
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

std::optional<DevicePrediction> PredictionOfFrame(const BodyFrame& frame,
                                                  const Rigid3d& master_color_from_device_depth,
                                                  std::chrono::microseconds set_timestamp) {
  const std::optional<std::size_t> body = SelectMostConfidentBody(frame.bodies, Confidence::kLow);
  if (!body) return std::nullopt;
  return DevicePrediction{
      PoseSampleFromBody(frame.bodies[*body], master_color_from_device_depth, set_timestamp),
      ComputeJointAngles(frame.bodies[*body])};
}

NamedPoses DevicePoses(std::string name,
                       const DeviceStream& stream,
                       int device,
                       const std::vector<SyncedSet>& sets,
                       const Rigid3d& master_color_from_device_depth) {
  NamedPoses out{std::move(name), {}, EmptyAngleSeries()};
  for (const SyncedSet& set : sets) {
    if (device >= set.num_devices() || !set.Has(device)) continue;
    const std::optional<DevicePrediction> prediction = PredictionOfFrame(
        stream.frames[*set.frame_index[device]], master_color_from_device_depth, set.timestamp);
    if (!prediction) continue;
    out.poses.push_back(prediction->pose);
    AppendAngles(&out.angles, set.timestamp, prediction->angles);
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

TruthPose TruthPoseOf(const GroundTruth& truth,
                      std::chrono::microseconds master_timestamp,
                      const JointPositions& joints_in_world_mm,
                      std::int64_t master_depth_delay_us) {
  const JointPositions joints = TrueJointsInMasterColor(truth, joints_in_world_mm);
  TruthPose pose;
  pose.timestamp = master_timestamp - std::chrono::microseconds(master_depth_delay_us);
  for (int j = 0; j < kNumJoints; ++j) pose.position_mm[j] = joints[j].cast<float>();
  return pose;
}

std::vector<TruthPose> TruthPoses(const GroundTruth& truth, std::int64_t master_depth_delay_us) {
  std::vector<TruthPose> out;
  out.reserve(truth.samples.size());
  for (const TruthSample& sample : truth.samples) {
    if (sample.joints_in_world_mm.empty()) continue;
    out.push_back(
        TruthPoseOf(truth, sample.master_timestamp, sample.joints_in_world_mm[0], master_depth_delay_us));
  }
  return out;
}

struct SessionEvaluator::Impl {
  struct Source {
    std::string name;
    StreamingMatcher<PoseSample> poses;
    StreamingMatcher<AngleSample> angles;
    MpjpeAccumulator mpjpe;
    AngleErrorAccumulator angle_error;
  };
  EvaluationOptions options;
  std::vector<PhaseWindow> phases;
  std::vector<Source> sources;
  std::int64_t truth_samples = 0;
};

SessionEvaluator::SessionEvaluator(const GroundTruth& truth,
                                   std::int64_t master_depth_delay_us,
                                   std::vector<std::string> source_names,
                                   const EvaluationOptions& options)
    : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  const std::chrono::microseconds shift(master_depth_delay_us);
  for (const PhaseGroundTruth& phase : truth.phases) {
    impl_->phases.push_back({phase.name, phase.start - shift, phase.end - shift});
  }
  const std::vector<std::string> angle_names = EmptyAngleSeries().names;
  impl_->sources.reserve(source_names.size());
  for (std::string& name : source_names) {
    impl_->sources.push_back({std::move(name),
                              StreamingMatcher<PoseSample>(options.mpjpe.match_tolerance),
                              StreamingMatcher<AngleSample>(options.angles.match_tolerance),
                              MpjpeAccumulator(options.mpjpe, impl_->phases),
                              AngleErrorAccumulator(angle_names, angle_names, options.angles, {})});
  }
}

SessionEvaluator::~SessionEvaluator() = default;

std::chrono::microseconds SessionEvaluator::NeedsPredictionsUntil(
    std::chrono::microseconds truth_time) const {
  return truth_time + std::max(impl_->options.mpjpe.match_tolerance, impl_->options.angles.match_tolerance);
}

void SessionEvaluator::AddPrediction(std::size_t source, const PoseSample& pose, const JointAngles& angles) {
  THROW_CHECK_LT(source, impl_->sources.size(), "no such source");
  Impl::Source& s = impl_->sources[source];
  s.poses.AddPrediction(pose);
  s.angles.AddPrediction(AngleSample{pose.timestamp, AngleValues(angles)});
}

void SessionEvaluator::AddTruth(const TruthPose& truth) {
  ++impl_->truth_samples;
  const std::vector<std::optional<double>> truth_angles = AngleValues(TruthAngles(truth));
  for (Impl::Source& s : impl_->sources) {
    s.mpjpe.Add(truth, s.poses.Match(truth.timestamp));
    const AngleSample* matched = s.angles.Match(truth.timestamp);
    s.angle_error.Add(truth.timestamp, truth_angles, matched ? &matched->values_deg : nullptr);
  }
}

SessionEvaluation SessionEvaluator::Result() const {
  SessionEvaluation out;
  out.phases = impl_->phases;
  out.truth_samples = impl_->truth_samples;
  for (const Impl::Source& s : impl_->sources) {
    SourceEvaluation evaluation;
    evaluation.name = s.name;
    evaluation.all = s.mpjpe.All();
    evaluation.phases = s.mpjpe.Phases();
    evaluation.angles = s.angle_error.All();
    out.sources.push_back(std::move(evaluation));
  }
  return out;
}

SessionEvaluation EvaluateSession(const EvaluationInputs& inputs, const EvaluationOptions& options) {
  options.Check();
  const GroundTruth& truth = *inputs.truth;
  std::vector<std::string> names;
  for (const NamedPoses& source : inputs.sources) names.push_back(source.name);
  SessionEvaluator evaluator(truth, inputs.master_depth_delay_us, names, options);
  std::vector<std::size_t> next(inputs.sources.size(), 0);
  for (const TruthPose& pose : TruthPoses(truth, inputs.master_depth_delay_us)) {
    const std::chrono::microseconds until = evaluator.NeedsPredictionsUntil(pose.timestamp);
    for (std::size_t s = 0; s < inputs.sources.size(); ++s) {
      const NamedPoses& source = inputs.sources[s];
      THROW_CHECK_EQ(source.poses.size(), source.angles.timestamps.size(), "poses and angles of one source");
      for (std::size_t& i = next[s]; i < source.poses.size() && source.poses[i].timestamp <= until; ++i) {
        JointAngles angles;
        for (int a = 0; a < kNumJointAngles; ++a) angles[a] = source.angles.values_deg[a][i];
        evaluator.AddPrediction(s, source.poses[i], angles);
      }
    }
    evaluator.AddTruth(pose);
  }
  SessionEvaluation out = evaluator.Result();
  if (inputs.calibration) out.calibration = EvaluateCalibration(*inputs.calibration, truth);
  return out;
}

StatusOr<SessionEvaluation> EvaluateFiles(const EvaluationFiles& files,
                                          const EvaluationOptions& options,
                                          std::vector<std::string>* warnings) {
  options.Check();
  THROW_CHECK(files.streams == nullptr || files.rig != nullptr, "device streams need the rig calibration");
  KINMOCAP_ASSIGN_OR_RETURN(const GroundTruth truth, ReadGroundTruthHeader(files.truth_dir));
  if (truth.devices.empty())
    return InvalidArgumentError(files.truth_dir.string() + ": the truth has no devices");
  KINMOCAP_ASSIGN_OR_RETURN(
      GroundTruthJointsReader joints,
      GroundTruthJointsReader::Open(files.truth_dir, static_cast<int>(truth.people.size())));
  KINMOCAP_ASSIGN_OR_RETURN(FusedStreamReader fused,
                            FusedStreamReader::Open(files.fused_jsonl, {files.strict}, warnings));

  std::unique_ptr<SessionSetReader> sets;
  std::vector<Rigid3d> transforms;
  std::vector<std::string> names;
  std::int64_t master_depth_delay_us = 0;
  if (files.streams != nullptr) {
    KINMOCAP_ASSIGN_OR_RETURN(sets, SessionSetReader::Open(*files.streams, *files.rig, SessionSyncOptions()));
    for (const DeviceJointMap& map : sets->maps()) transforms.push_back(map.master_color_from_device_depth());
    for (std::size_t d = 0; d < transforms.size(); ++d)
      names.push_back(d == 0 ? "master" : "sub" + std::to_string(d));
    master_depth_delay_us = files.streams->sources[0]->info().depth_delay_off_color_us;
  }
  const std::size_t fused_source = names.size();
  names.push_back("fused");
  SessionEvaluator evaluator(truth, master_depth_delay_us, names, options);

  // Each reader adds what it reads at once (the matchers hold what is early) and stops past `until`.
  bool sets_ended = sets == nullptr, fused_ended = false;
  std::chrono::microseconds last_set_time = std::chrono::microseconds::min();
  std::chrono::microseconds last_fused_time = std::chrono::microseconds::min();
  auto read_until = [&](std::chrono::microseconds until) -> Status {
    while (!sets_ended && last_set_time <= until) {
      const SyncedSet* set = nullptr;
      std::vector<const BodyFrame*> frames;
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, sets->Next(&set, &frames));
      if (!more) {
        sets_ended = true;
        break;
      }
      last_set_time = set->timestamp;
      for (std::size_t d = 0; d < frames.size(); ++d) {
        if (frames[d] == nullptr) continue;
        const std::optional<DevicePrediction> prediction =
            PredictionOfFrame(*frames[d], transforms[d], set->timestamp);
        if (prediction) evaluator.AddPrediction(d, prediction->pose, prediction->angles);
      }
    }
    FusedFrame frame;
    while (!fused_ended && last_fused_time <= until) {
      KINMOCAP_ASSIGN_OR_RETURN(const bool more, fused.Next(&frame));
      if (!more) {
        fused_ended = true;
        break;
      }
      last_fused_time = frame.timestamp;
      if (frame.bodies.empty()) continue;
      evaluator.AddPrediction(fused_source,
                              PoseSampleFromFused(frame.bodies.front(), frame.timestamp),
                              ComputeJointAngles(frame.bodies.front()));
    }
    return Status::Ok();
  };

  TruthJointsRow row;
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, joints.Next(&row));
    if (!more) break;
    if (row.person != 0) continue;
    const TruthPose pose =
        TruthPoseOf(truth, row.master_timestamp, row.joints_in_world_mm, master_depth_delay_us);
    KINMOCAP_RETURN_IF_ERROR(read_until(evaluator.NeedsPredictionsUntil(pose.timestamp)));
    evaluator.AddTruth(pose);
  }
  SessionEvaluation out = evaluator.Result();
  if (files.rig != nullptr) out.calibration = EvaluateCalibration(*files.rig, truth);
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
