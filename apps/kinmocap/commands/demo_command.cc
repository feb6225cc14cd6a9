#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/overlay_renderer.h"
#include "kinmocap/pipeline/evaluation.h"
#include "kinmocap/sim/simulator.h"

#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/fuse_outputs.h"
#include "commands/simulation_files.h"

#include <cmath>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::ClaimSimulationFolder;
using internal::Clock;
using internal::Fixed;
using internal::FuseOutputs;
using internal::Guard;
using internal::ProgressLogger;
using internal::SecondsSince;
using internal::SimulationFiles;
using internal::WriteFuseOutputs;
using internal::WriteSimulation;
namespace fs = std::filesystem;

// The overlay for one set: every device's selected body and the fused body.
cv::Mat RenderSetOverlay(const std::vector<DeviceStream>& streams,
                         const SyncedSet& set,
                         const FusedFrame& fused,
                         const std::vector<Rigid3d>& transforms,
                         const CameraIntrinsics& intrinsics,
                         const std::optional<FloorPlane>& floor,
                         const std::string& caption) {
  OverlayInput input;
  input.master_color = intrinsics;
  for (std::size_t d = 0; d < streams.size(); ++d) {
    std::optional<OverlaySkeleton> skeleton;
    if (set.Has(static_cast<int>(d))) {
      const BodyFrame& frame = streams[d].frames[*set.frame_index[d]];
      if (!frame.bodies.empty()) {
        skeleton = OverlaySkeletonFromBody(
            d == 0 ? "master" : "sub " + std::to_string(d), frame.bodies.front(), transforms[d]);
      }
    }
    input.device_skeletons.push_back(skeleton);
  }
  if (!fused.bodies.empty()) input.fused = OverlaySkeletonFromFused("fused", fused.bodies.front());
  input.floor = floor;
  input.caption = caption;
  return RenderOverlay(input, OverlayOptions());
}

// The demo's two simulated takes of the same rig (same devices, same seed): the experiment (the default
// preset's phases) and the calibration walk (the person walking through the capture volume, which makes
// the devices' depth offsets observable); written to sim/ and sim_calibration_walk/.
struct DemoTakes {
  SimulatorOptions experiment_options;
  SimulationResult experiment;
  std::vector<fs::path> experiment_files;
  SimulatorOptions walk_options;
  SimulationResult walk;
  std::vector<fs::path> walk_files;
};

StatusOr<DemoTakes> SimulateDemoTakes(const SimulatorOptions& experiment_options, OutputSet* outputs) {
  DemoTakes takes;
  takes.experiment_options = experiment_options;
  spdlog::info("simulating (seed {})", experiment_options.seed);
  takes.experiment = Simulate(experiment_options, ProgressLogger("simulate"));
  KINMOCAP_RETURN_IF_ERROR(
      ClaimSimulationFolder(outputs, "sim", SimulationFiles(takes.experiment), /*force=*/true));
  KINMOCAP_ASSIGN_OR_RETURN(takes.experiment_files,
                            WriteSimulation(outputs, "sim", experiment_options, takes.experiment));

  takes.walk_options = CalibrationWalkPreset();
  takes.walk_options.seed = experiment_options.seed;
  spdlog::info("simulating the calibration walk (seed {})", takes.walk_options.seed);
  takes.walk = Simulate(takes.walk_options, ProgressLogger("simulate calibration walk"));
  KINMOCAP_RETURN_IF_ERROR(
      ClaimSimulationFolder(outputs, "sim_calibration_walk", SimulationFiles(takes.walk), /*force=*/true));
  KINMOCAP_ASSIGN_OR_RETURN(takes.walk_files,
                            WriteSimulation(outputs, "sim_calibration_walk", takes.walk_options, takes.walk));
  return takes;
}

// The calibration used (from the walk, written to calibration.json) and, for comparison, the one the
// experiment take itself gives (the person stays near the centre, so the depth offsets are not
// observable and the rigid fit is kept).
struct DemoCalibrations {
  CalibrateSessionResult walk;
  CalibrateSessionResult experiment;
};

StatusOr<DemoCalibrations> CalibrateDemo(const DemoTakes& takes, OutputSet* outputs) {
  DemoCalibrations calibrations;
  spdlog::info("calibrating from body joints (calibration walk)");
  // The walk also gives the world frame (floor, up, origin below the rig centre; Z up), as `calibrate` does,
  // so that calibration.json serves `export` and `view` directly.
  CalibrateSessionOptions walk_options;
  walk_options.world_frame = WorldFrameOptions{};
  KINMOCAP_ASSIGN_OR_RETURN(calibrations.walk, CalibrateSession(takes.walk.streams, walk_options));
  if (!calibrations.walk.rig.world)
    spdlog::warn("demo: no world frame: {}", calibrations.walk.world_frame_error);
  KINMOCAP_RETURN_IF_ERROR(WriteRigCalibration(outputs->Staged("calibration.json"), calibrations.walk.rig));
  spdlog::info("calibrating from body joints (experiment take, for comparison)");
  KINMOCAP_ASSIGN_OR_RETURN(calibrations.experiment,
                            CalibrateSession(takes.experiment.streams, CalibrateSessionOptions()));
  return calibrations;
}

// The experiment fused by kinmocap (fused/) and by the paper's rule (fused_paper/).
struct DemoFusions {
  FuseSessionResult kinmocap;
  FuseOutputs kinmocap_files;
  FuseSessionResult paper;
  FuseOutputs paper_files;
};

StatusOr<DemoFusions> FuseDemo(const DemoTakes& takes, const RigCalibration& rig, OutputSet* outputs) {
  spdlog::info("fusing (kinmocap, and the paper's rule for comparison)");
  auto fuse =
      [&](FusionMethod method, const char* sub, FuseSessionResult* result, FuseOutputs* files) -> Status {
    FuseSessionOptions options;
    options.fusion.method = method;
    KINMOCAP_ASSIGN_OR_RETURN(*result, FuseSession(takes.experiment.streams, rig, options));
    KINMOCAP_ASSIGN_OR_RETURN(*files,
                              WriteFuseOutputs(outputs, sub, *result, options, {{"command", "demo"}}));
    return Status::Ok();
  };
  DemoFusions fusions;
  KINMOCAP_RETURN_IF_ERROR(
      fuse(FusionMethod::kKinmocap, "fused", &fusions.kinmocap, &fusions.kinmocap_files));
  KINMOCAP_RETURN_IF_ERROR(fuse(FusionMethod::kPaper, "fused_paper", &fusions.paper, &fusions.paper_files));
  return fusions;
}

// Every device alone, as fusion sees it (through its DeviceJointMap, on kinmocap's synchronized sets), and
// both fusions against the truth; the calibration against the truth's extrinsics.
SessionEvaluation EvaluateDemo(const DemoTakes& takes,
                               const RigCalibration& rig,
                               const RigStreams& placed,
                               const DemoFusions& fusions) {
  spdlog::info("evaluating against ground truth");
  EvaluationInputs inputs;
  inputs.truth = &takes.experiment.truth;
  inputs.master_depth_delay_us = takes.experiment.streams[0].info.depth_delay_off_color_us;
  inputs.calibration = rig;
  for (std::size_t d = 0; d < placed.streams.size(); ++d) {
    inputs.sources.push_back(DevicePoses(d == 0 ? "master" : "sub" + std::to_string(d),
                                         placed.streams[d],
                                         static_cast<int>(d),
                                         fusions.kinmocap.sync.result.sets,
                                         placed.master_color_from_device_depth[d]));
  }
  inputs.sources.push_back(FusedPoses("fused(paper)", fusions.paper.fused.frames));
  inputs.sources.push_back(FusedPoses("fused(kinmocap)", fusions.kinmocap.fused.frames));
  return EvaluateSession(inputs, EvaluationOptions());
}

// One overlay per phase (overlay_<phase>.png), at the synchronized set nearest the phase's middle; none
// without the master's colour intrinsics. Returns their final paths.
StatusOr<std::vector<fs::path>> RenderPhaseOverlays(const DemoTakes& takes,
                                                    const RigCalibration& rig,
                                                    const RigStreams& placed,
                                                    const FuseSessionResult& fused,
                                                    const std::vector<PhaseWindow>& phases,
                                                    OutputSet* outputs) {
  std::vector<fs::path> overlays;
  const std::optional<CameraIntrinsics> intrinsics = MasterColorIntrinsics(takes.experiment.streams, rig);
  const std::vector<SyncedSet>& sets = fused.sync.result.sets;
  if (!intrinsics || sets.empty()) return overlays;
  const GroundTruth& truth = takes.experiment.truth;
  const Rigid3d master_color_from_world =
      truth.master_color_from_master_depth * truth.devices[0].world_from_device_depth.Inverse();
  const FloorPlane floor = FloorPlaneFromRigid(master_color_from_world);
  for (const PhaseWindow& phase : phases) {
    const std::chrono::microseconds middle = (phase.start + phase.end) / 2;
    std::size_t best = 0;
    for (std::size_t i = 0; i < sets.size(); ++i) {
      if (std::abs((sets[i].timestamp - middle).count()) <
          std::abs((sets[best].timestamp - middle).count())) {
        best = i;
      }
    }
    const cv::Mat image =
        RenderSetOverlay(placed.streams,
                         sets[best],
                         fused.fused.frames[best],
                         placed.master_color_from_device_depth,
                         *intrinsics,
                         floor,
                         "phase " + phase.name + ", t = " + Fixed(sets[best].timestamp.count() * 1e-6, 2) +
                             " s, master colour camera");
    const std::string name = "overlay_" + phase.name + ".png";
    KINMOCAP_RETURN_IF_ERROR(WriteOverlayPng(outputs->Staged(name), image));
    overlays.push_back(outputs->folder() / name);
  }
  return overlays;
}

// The simulated displacement along device d's rays is offset + scale · distance; this is it at the rig
// radius, where the calibration walk's person mostly is.
double TrueDepthOffsetAtRigRadiusMm(const DemoTakes& takes, std::size_t d) {
  const DeviceGroundTruth& device = takes.experiment.truth.devices[d];
  return device.depth_offset_mm + device.depth_scale * takes.experiment_options.rig.radius_mm;
}

// What the demo prints about the calibrations: the used one's error against the truth, its depth offsets
// against the true ones, and the experiment take's calibration for comparison.
void PrintDemoCalibration(const DemoTakes& takes,
                          const DemoCalibrations& calibrations,
                          const SessionEvaluation& evaluation,
                          std::ostream& out) {
  const CalibrateSessionResult& calibration = calibrations.walk;
  const GroundTruth& truth = takes.experiment.truth;
  out << "\ncalibration from joints on the " << Fixed(takes.walk_options.duration_s, 0)
      << " s calibration walk (" << calibration.rig.devices.size() - 1 << " subordinates";
  out << (calibration.summary.depth_offsets_estimated ? ", depth offsets estimated" : ", rigid fit")
      << "), error vs truth:\n"
      << FormatCalibrationTable(evaluation);
  if (calibration.summary.depth_offsets_estimated) {
    out << "  depth offsets, mm along the rays (estimated / true at the rig radius):";
    for (std::size_t d = 0; d < calibration.rig.devices.size() && d < truth.devices.size(); ++d) {
      out << "  " << calibration.rig.devices[d].serial << " "
          << Fixed(calibration.rig.devices[d].depth_offset_mm, 1) << " / "
          << Fixed(TrueDepthOffsetAtRigRadiusMm(takes, d), 1);
    }
    out << "\n";
  }
  out << "  for comparison, calibrated from the experiment take itself (person near the centre, "
      << (calibrations.experiment.summary.depth_offsets_estimated ? "depth offsets estimated"
                                                                  : "depth offsets not observable")
      << "):";
  for (const CalibrationEvaluation& device : EvaluateCalibration(calibrations.experiment.rig, truth)) {
    out << "  " << device.serial << " " << Fixed(device.error.translation_mm, 2) << " mm "
        << Fixed(device.error.rotation_deg, 3) << " deg";
  }
  out << "\n";
}

// report.json (docs/formats.md, "report.json").
nlohmann::ordered_json DemoReport(const DemoTakes& takes,
                                  const DemoCalibrations& calibrations,
                                  const DemoFusions& fusions,
                                  const SessionEvaluation& evaluation,
                                  const std::vector<fs::path>& overlays,
                                  const fs::path& out_dir,
                                  double elapsed_s) {
  const CalibrateSessionResult& calibration = calibrations.walk;
  const SyncReport& sync = fusions.kinmocap.sync.result.report;
  nlohmann::ordered_json report = {{"format", "kinmocap-report"}, {"version", 1}, {"command", "demo"}};
  report["seed"] = takes.experiment_options.seed;
  report["evaluation"] = EvaluationToJson(evaluation);
  nlohmann::ordered_json holdout = nlohmann::ordered_json::array();
  for (const HoldoutResidual& h : calibration.holdout) {
    holdout.push_back(
        {{"serial", h.serial}, {"pairs", h.pairs}, {"rms_mm", h.rms_mm}, {"median_mm", h.median_mm}});
  }
  report["calibration_holdout_residual"] = holdout;
  report["sync"] = {{"sets_made", sync.sets_made},
                    {"sets_with_all_devices", sync.sets_with_all_devices},
                    {"max_residual_us", sync.max_residual_us}};
  report["elapsed_s"] = elapsed_s;
  report["calibration_take"] = {{"preset", "calibration_walk"},
                                {"duration_s", takes.walk_options.duration_s},
                                {"depth_offsets_estimated", calibration.summary.depth_offsets_estimated},
                                {"depth_offset_report", calibration.summary.depth_offset_report}};
  nlohmann::ordered_json offsets = nlohmann::ordered_json::array();
  for (std::size_t d = 0; d < calibration.rig.devices.size() && d < takes.experiment.truth.devices.size();
       ++d) {
    offsets.push_back({{"serial", calibration.rig.devices[d].serial},
                       {"estimated_mm", calibration.rig.devices[d].depth_offset_mm},
                       {"sigma_mm", calibration.rig.devices[d].depth_offset_sigma_mm},
                       {"true_at_rig_radius_mm", TrueDepthOffsetAtRigRadiusMm(takes, d)}});
  }
  report["calibration_take"]["depth_offsets"] = offsets;
  nlohmann::ordered_json standing = nlohmann::ordered_json::array();
  for (const CalibrationEvaluation& device :
       EvaluateCalibration(calibrations.experiment.rig, takes.experiment.truth)) {
    standing.push_back({{"serial", device.serial},
                        {"translation_error_mm", device.error.translation_mm},
                        {"rotation_error_deg", device.error.rotation_deg}});
  }
  report["calibration_from_experiment_take"] = standing;
  const FuseOutputs& kinmocap = fusions.kinmocap_files;
  report["outputs"] = {{"simulation", (out_dir / "sim").string()},
                       {"calibration_walk", (out_dir / "sim_calibration_walk").string()},
                       {"calibration", (out_dir / "calibration.json").string()},
                       {"fused", kinmocap.fused_jsonl.string()},
                       {"fused_paper", fusions.paper_files.fused_jsonl.string()},
                       {"fused_csv", kinmocap.fused_csv.string()},
                       {"angles", kinmocap.angles_csv.string()},
                       {"projections", kinmocap.projections_csv.string()},
                       {"sync_report", kinmocap.sync_report.string()}};
  nlohmann::ordered_json overlay_list = nlohmann::ordered_json::array();
  for (const fs::path& path : overlays) overlay_list.push_back(path.string());
  report["outputs"]["overlays"] = overlay_list;
  return report;
}

void PrintDemoOutputs(const DemoTakes& takes,
                      const DemoFusions& fusions,
                      const std::vector<fs::path>& overlays,
                      const fs::path& out_dir,
                      std::ostream& out) {
  const FuseOutputs& kinmocap = fusions.kinmocap_files;
  const FuseOutputs& paper = fusions.paper_files;
  out << "\noutputs:\n";
  out << "  simulation   " << (out_dir / "sim").string() << "/ (" << takes.experiment_files.size()
      << " files)\n";
  out << "  calib. walk  " << (out_dir / "sim_calibration_walk").string() << "/ (" << takes.walk_files.size()
      << " files)\n";
  out << "  calibration  " << (out_dir / "calibration.json").string() << "\n";
  out << "  fused        " << kinmocap.fused_jsonl.string() << ", " << kinmocap.fused_csv.string() << "\n";
  out << "  paper's rule " << paper.fused_jsonl.string() << ", " << paper.fused_csv.string() << "\n";
  out << "  angles       " << kinmocap.angles_csv.string() << "\n";
  out << "  projections  " << kinmocap.projections_csv.string() << "\n";
  out << "  sync report  " << kinmocap.sync_report.string() << "\n";
  for (const fs::path& path : overlays) out << "  overlay      " << path.string() << "\n";
  out << "  report       " << (out_dir / "report.json").string() << "\n";
  out << "look at it:\n";
  out << "  kinmocap view " << out_dir.string() << "        (the take in 3-D in the browser)\n";
  out << "  kinmocap report " << out_dir.string() << " --out " << (out_dir / "report.html").string()
      << "   (one page of plots)\n";
  out << "  kinmocap export " << (out_dir / "fused" / "fused.jsonl").string() << " --calib "
      << (out_dir / "calibration.json").string() << " --format bvh --out take.bvh   (Blender, Unity)\n";
}

}  // namespace

// The demo: simulate -> calibrate -> fuse (twice) -> evaluate -> overlays -> report, every file staged in
// the demo's folder and replaced together at the end.
Status RunDemoImpl(const DemoCommandOptions& command, std::ostream& out) {
  return Guard("demo", [&]() -> Status {
    const Clock::time_point start = Clock::now();
    SimulatorOptions experiment_options = DefaultPreset();
    if (command.seed) experiment_options.seed = *command.seed;
    experiment_options.Check();
    out << "kinmocap demo: " << experiment_options.rig.num_devices << " simulated Azure Kinects, "
        << Fixed(experiment_options.duration_s, 0) << " s, phases:";
    for (const PhaseOptions& phase : experiment_options.phases) out << " " << phase.name;
    out << std::endl;
    KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(command.out_dir, {}));
    KINMOCAP_ASSIGN_OR_RETURN(const DemoTakes takes, SimulateDemoTakes(experiment_options, &outputs));
    KINMOCAP_ASSIGN_OR_RETURN(const DemoCalibrations calibrations, CalibrateDemo(takes, &outputs));
    const RigCalibration& rig = calibrations.walk.rig;
    KINMOCAP_ASSIGN_OR_RETURN(const DemoFusions fusions, FuseDemo(takes, rig, &outputs));
    KINMOCAP_ASSIGN_OR_RETURN(const RigStreams placed, ApplyRig(takes.experiment.streams, rig));
    const SessionEvaluation evaluation = EvaluateDemo(takes, rig, placed, fusions);
    KINMOCAP_ASSIGN_OR_RETURN(
        const std::vector<fs::path> overlays,
        RenderPhaseOverlays(takes, rig, placed, fusions.kinmocap, evaluation.phases, &outputs));
    const nlohmann::ordered_json report =
        DemoReport(takes, calibrations, fusions, evaluation, overlays, command.out_dir, SecondsSince(start));

    PrintDemoCalibration(takes, calibrations, evaluation, out);
    const SyncReport& sync = fusions.kinmocap.sync.result.report;
    out << "\naccuracy per phase (master colour frame):\n" << FormatEvaluationTable(evaluation);
    out << "\nsynchronized sets: " << sync.sets_made << ", largest residual " << sync.max_residual_us
        << " us\n";
    KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(outputs.Staged("report.json"), report.dump(2) + "\n"));
    KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
    PrintDemoOutputs(takes, fusions, overlays, command.out_dir, out);
    out << "done in " << Fixed(SecondsSince(start), 1) << " s\n";
    return Status::Ok();
  });
}

}  // namespace kinmocap
