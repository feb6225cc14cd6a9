// File: evaluation.h
// -----------------------------------------------------------------------------
// Evaluation of a session against simulator ground truth: MPJPE (overall, per
// phase, per joint) and joint-angle RMSE for every named prediction source (each
// device alone, each fusion variant), and the extrinsic error of a calibration.
// The result is printed as the demo's table and written as report.json (layout
// in docs/formats.md).
//
// Example:
//   EvaluationInputs inputs{&truth, master_depth_delay_us};
//   inputs.sources.push_back({"fused", PoseSamplesFromFused(fused.frames)});
//   SessionEvaluation evaluation = EvaluateSession(inputs, {});
//   std::cout << FormatEvaluationTable(evaluation);
#pragma once

#include "kinmocap/camera/device.h"
#include "kinmocap/eval/metrics.h"
#include "kinmocap/model/fused_body.h"
#include "kinmocap/model/rig_calibration.h"
#include "kinmocap/model/synced_set.h"
#include "kinmocap/sim/ground_truth.h"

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
