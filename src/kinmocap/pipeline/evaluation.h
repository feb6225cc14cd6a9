// File: evaluation.h
// -----------------------------------------------------------------------------
// Evaluation of a session against simulator ground truth: MPJPE (overall, per
// phase, per joint) and joint-angle RMSE for every named prediction source (each
// device alone, each fusion variant), and the extrinsic error of a calibration.
// The result is printed as the demo's table and written as report.json (layout
// in docs/formats.md).
//
// One pass over time (SessionEvaluator): the truth and every source's
// predictions come in time order and are matched as they come
// (eval/metrics.h StreamingMatcher), so only the predictions within the match
// tolerance of the current truth time are held. EvaluateSession runs it over
// series in memory (the demo); EvaluateFiles over a take's files (the `eval`
// command): the truth read row by row, the fused stream frame by frame, each
// device set by set — memory does not grow with the take.
//
// Example:
//   EvaluationInputs inputs{&truth, master_depth_delay_us};
//   inputs.sources.push_back({"fused", PoseSamplesFromFused(fused.frames)});
//   SessionEvaluation evaluation = EvaluateSession(inputs, {});
//   std::cout << FormatEvaluationTable(evaluation);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/eval/metrics.h"
#include "kinmocap/kinematics/joint_angles.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/pipeline/fuse_stages.h"
#include "kinmocap/sim/ground_truth.h"

#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace kinmocap {

struct NamedPoses {
  std::string name;               // "master", "sub1", "fused", ...
  std::vector<PoseSample> poses;  // master colour frame, set timestamps
  AngleSeries angles;             // paper angles A..L of the same poses
};

// Device d alone: per synchronized set holding it, its most confident body mapped into the master colour
// frame.
NamedPoses DevicePoses(std::string name,
                       const DeviceStream& stream,
                       int device,
                       const std::vector<SyncedSet>& sets,
                       const Rigid3d& master_color_from_device_depth);
// Person 0 (the first body) of every fused frame.
NamedPoses FusedPoses(std::string name, const std::vector<FusedFrame>& frames);

struct EvaluationInputs {
  const GroundTruth* truth = nullptr;
  // The truth's samples are stamped with the master's device (depth) timestamps; fused sets with the
  // master colour time. This is subtracted from the truth's times (the master's depth_delay_off_color_us).
  std::int64_t master_depth_delay_us = 0;
  std::vector<NamedPoses> sources;
  std::optional<RigCalibration> calibration;  // evaluated against the truth's extrinsics when given
};

struct SourceEvaluation {
  std::string name;
  MpjpeSummary all;
  std::vector<MpjpeSummary> phases;  // truth phase order
  AngleErrorSummary angles;
};

struct CalibrationEvaluation {
  std::string serial;
  ExtrinsicError error;          // against the true master_depth_from_device_depth
  double residual_rms_mm = 0.0;  // the calibration's own residual
};

struct SessionEvaluation {
  std::vector<PhaseWindow> phases;
  std::vector<SourceEvaluation> sources;
  std::vector<CalibrationEvaluation> calibration;  // subordinates only
  std::int64_t truth_samples = 0;
};

struct EvaluationOptions {
  MpjpeOptions mpjpe;
  AngleErrorOptions angles;
  void Check() const {
    mpjpe.Check();
    angles.Check();
  }
};

// The evaluation of named sources against the truth in one pass over time. Per source, predictions
// are added in non-decreasing time; before AddTruth(pose), every source must have been given all its
// predictions up to NeedsPredictionsUntil(pose.timestamp) (later ones may come early: they are held).
// Truth poses come in non-decreasing time. Result() equals EvaluateSession's figures bit for bit.
class SessionEvaluator {
 public:
  // `truth`: its phases (shifted by the master's depth delay as TruthPoses does); samples unused.
  SessionEvaluator(const GroundTruth& truth,
                   std::int64_t master_depth_delay_us,
                   std::vector<std::string> source_names,
                   const EvaluationOptions& options);
  ~SessionEvaluator();

  std::chrono::microseconds NeedsPredictionsUntil(std::chrono::microseconds truth_time) const;
  // A prediction of source `source` (index into source_names) and its paper angles.
  void AddPrediction(std::size_t source, const PoseSample& pose, const JointAngles& angles);
  void AddTruth(const TruthPose& truth);
  // MPJPE (all, per phase) and angle errors per source; `calibration` left empty.
  SessionEvaluation Result() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A device's prediction in one synchronized set: its most confident body (at least one joint LOW),
// mapped into the master colour frame, and that body's angles; nullopt without a body.
struct DevicePrediction {
  PoseSample pose;
  JointAngles angles;
};
std::optional<DevicePrediction> PredictionOfFrame(const BodyFrame& frame,
                                                  const Rigid3d& master_color_from_device_depth,
                                                  std::chrono::microseconds set_timestamp);

// Truth person 0 of one capture (joints in the world frame) as a TruthPose on the set clock (`truth`: its
// devices and master_color_from_master_depth).
TruthPose TruthPoseOf(const GroundTruth& truth,
                      std::chrono::microseconds master_timestamp,
                      const JointPositions& joints_in_world_mm,
                      std::int64_t master_depth_delay_us);

// What EvaluateFiles reads: the truth folder (io/ground_truth_file.h), fused.jsonl, and optionally every
// device's stream with the rig calibration that places them (each device alone, on the synchronized sets
// SessionSetReader makes with the default sync options).
struct EvaluationFiles {
  std::filesystem::path truth_dir;
  std::filesystem::path fused_jsonl;
  const SessionSources* streams = nullptr;  // optional; needs `rig`
  const RigCalibration* rig = nullptr;      // with streams: places them; alone: evaluated against the truth
  bool strict = false;                      // the fused stream's impossible samples are errors
};
// Sources "master", "sub1", ... (with streams), then "fused". Warnings of the fused stream's reader go to
// *warnings. Errors name the file and line or frame.
StatusOr<SessionEvaluation> EvaluateFiles(const EvaluationFiles& files,
                                          const EvaluationOptions& options,
                                          std::vector<std::string>* warnings);

// Truth person 0 in the master colour frame, on the set clock, and its angles.
std::vector<TruthPose> TruthPoses(const GroundTruth& truth, std::int64_t master_depth_delay_us);
SessionEvaluation EvaluateSession(const EvaluationInputs& inputs, const EvaluationOptions& options);

// The extrinsic error of every subordinate of `calibration` against the truth's device of the same
// serial (devices the truth lacks are left out), in calibration order.
std::vector<CalibrationEvaluation> EvaluateCalibration(const RigCalibration& calibration,
                                                       const GroundTruth& truth);

// Fixed-width table: one row per phase (+ "all"), one column per source, MPJPE mm (coverage %).
std::string FormatEvaluationTable(const SessionEvaluation& evaluation);
std::string FormatCalibrationTable(const SessionEvaluation& evaluation);
// report.json content (docs/formats.md, "report.json").
nlohmann::ordered_json EvaluationToJson(const SessionEvaluation& evaluation);

}  // namespace kinmocap
