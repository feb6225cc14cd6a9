#include "kinmocap/pipeline/accuracy_suite.h"

#include "kinmocap/calib/joint_calibration.h"
#include "kinmocap/eval/quality.h"
#include "kinmocap/sim/rig.h"
#include "kinmocap/util/check.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sstream>

namespace kinmocap {
namespace {

std::string Num(const std::optional<double>& value, int decimals) {
  if (!value) return "-";
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.*f", decimals, *value);
  return buffer;
}
std::string Num(double value, int decimals) { return Num(std::optional<double>(value), decimals); }

SimulatorOptions Preset(std::string_view name) {
  StatusOr<SimulatorOptions> options = PresetByName(name);
  THROW_CHECK(options.ok(), "built-in preset missing");
  return *options;
}

// Shortens a take, scaling its phases and effect windows with it.
void SetDuration(SimulatorOptions* options, double duration_s) {
  const double scale = duration_s / options->duration_s;
  options->duration_s = duration_s;
  for (PhaseOptions& phase : options->phases) {
    phase.start_s *= scale;
    phase.end_s *= scale;
  }
  for (OccluderOptions& o : options->effects.occluders) {
    o.start_s *= scale;
    o.end_s *= scale;
  }
  for (StrongLightOptions& l : options->effects.strong_light) {
    l.start_s *= scale;
    l.end_s = std::min(l.end_s, 1e8) * scale;
  }
}

void SinglePhase(SimulatorOptions* options, const std::string& name) {
  options->phases = {{name, 0.0, options->duration_s}};
}

}  // namespace

std::vector<AccuracyScenario> AccuracyScenarios(bool small,
                                                const std::optional<SimulatorOptions>& cmu,
                                                std::int64_t seed) {
  std::vector<AccuracyScenario> out;
  const double take_s = small ? 12.0 : 60.0;
  auto add = [&](std::string name, std::string description, SimulatorOptions options, double duration_s) {
    if (options.duration_s != duration_s) SetDuration(&options, duration_s);
    options.seed = seed + static_cast<std::int64_t>(out.size());
    out.push_back({std::move(name), std::move(description), std::move(options)});
  };

  add("paper_phases",
      "the paper's four phases: normal, subordinate 1 occluded, subordinate 2 occluded, master in strong "
      "light",
      DefaultPreset(),
      small ? 20.0 : 60.0);

  SimulatorOptions turning = Preset("turning");
  SinglePhase(&turning, "turning");
  add("turning",
      "a person turning on the spot at 30 deg/s in the middle of the rig (every device sees the back)",
      turning,
      take_s);

  SimulatorOptions back = Preset("arm_raises");
  back.people[0].motion.heading_deg =
      60.0;  // between the master (0 deg) and sub1 (120 deg): sub2 sees the back
  SinglePhase(&back, "back_view");
  add("back_view",
      "subordinate 2 sees only the person's back for the whole take (every frame mirrored)",
      back,
      take_s);

  SimulatorOptions walk = Preset("walk_circle");
  SinglePhase(&walk, "walk_circle");
  add("walk_circle", "walking a 1 m circle through the rig at 0.8 m/s", walk, take_s);

  SimulatorOptions crossing = Preset("walk_circle");
  crossing.people[0].motion.walk_radius_mm = 900.0;
  crossing.people[0].motion.walk_counter_clockwise = true;
  PersonOptions second;
  second.height_mm = 1620.0;
  second.motion.type = MotionType::kWalkCircle;
  second.motion.walk_radius_mm = 1300.0;
  second.motion.walk_speed_mm_per_s = 900.0;
  second.motion.walk_counter_clockwise = false;
  crossing.people.push_back(second);
  SinglePhase(&crossing, "crossing");
  add("crossing",
      "two people walking concentric circles (0.9 m, 1.3 m) in opposite directions, passing each other",
      crossing,
      take_s);

  SimulatorOptions range = Preset("arm_raises");
  {
    std::vector<Rigid3d> poses = DevicePoses(range.rig);
    const double azimuth = 2.0 * std::numbers::pi * 2.0 / 3.0;
    const Eigen::Vector3d position(
        3800.0 * std::cos(azimuth), 3800.0 * std::sin(azimuth), range.rig.height_mm);
    poses[2] = LookAtPose(position, Eigen::Vector3d(0, 0, range.rig.look_at_height_mm));
    range.rig.placement = PlacementPreset::kExplicit;
    range.rig.world_from_device_depth = poses;
  }
  SinglePhase(&range, "range_limit");
  add("range_limit", "subordinate 2 at 3.8 m, at the end of the NFOV unbinned range (3.86 m)", range, take_s);

  SimulatorOptions drops = Preset("arm_raises");
  drops.effects.frame_drops.probability = 0.10;
  SinglePhase(&drops, "frame_drops");
  add("frame_drops", "every device loses 10% of its frames", drops, take_s);

  SimulatorOptions offset = Preset("arm_raises");
  offset.rig.clock_offset_us = {0, 0, 1'500};
  SinglePhase(&offset, "clock_offset");
  add("clock_offset",
      "subordinate 2's clock runs 1.5 ms off the master (no delay metadata): found by --sync auto",
      offset,
      take_s);

  SimulatorOptions standing = Preset("arm_raises");
  standing.people[0].motion.type = MotionType::kStanding;
  SinglePhase(&standing, "standing");
  add("standing", "a person standing still (jitter at rest)", standing, small ? 10.0 : 30.0);

  if (cmu) {
    SimulatorOptions real = *cmu;
    add("cmu_walk",
        "real motion: CMU motion-capture subject 131 (BVH)",
        real,
        std::min(real.duration_s, take_s));
  }

  // Last, so that the scenarios above keep their seeds. The tracker reports the truth: what the temporal
  // filter costs where there is nothing to smooth (issue 13: a filter that never makes things worse).
  SimulatorOptions exact = Preset("walk_circle");
  exact.noise.enabled = false;
  exact.effects.left_right_swap.enabled = false;
  exact.effects.frame_drops.enabled = false;
  SinglePhase(&exact, "noiseless");
  add("noiseless",
      "walking the 1 m circle at 0.8 m/s with every joint reported exactly (no tracker noise, no mirrored "
      "bodies, no drops)",
      exact,
      take_s);

  // Fast motion (issue 13 item 5: the filter must not cost accuracy or bone lengths where joints move
  // at >= 1.5 m/s): full squats every 1.2 s with the arms forward.
  SimulatorOptions fast = Preset("arm_raises");
  fast.people[0].motion.type = MotionType::kSquats;
  fast.people[0].motion.period_s = 1.2;
  SinglePhase(&fast, "fast_squats");
  add("fast_squats",
      "full squats every 1.2 s, arms forward (hands 1.9 m/s, head 1.6 m/s, pelvis 1.1 m/s at peak)",
      fast,
      take_s);
  return out;
}

void AccuracySuiteOptions::Check() const {
  fuse.Check();
  calibrate.Check();
  metrics.Check();
}

const MethodAccuracy* ScenarioAccuracy::Method(std::string_view method_name) const {
  for (const MethodAccuracy& m : methods) {
    if (m.name == method_name) return &m;
  }
  return nullptr;
}

bool AccuracySuiteResult::AllGoalsMet() const {
  for (const ScenarioAccuracy& s : scenarios) {
    for (const GoalCheck& g : s.goals) {
      if (!g.passed) return false;
    }
  }
  return true;
}

namespace {

// All bodies of device d alone, mapped into the master colour frame, with its tracker ids.
std::vector<PredictedFrame> DeviceAlone(const DeviceStream& stream,
                                        int device,
                                        const std::vector<SyncedSet>& sets,
                                        const Rigid3d& master_color_from_device_depth) {
  std::vector<PredictedFrame> out;
  for (const SyncedSet& set : sets) {
    if (!set.Has(device)) continue;
    const BodyFrame& frame = stream.frames[*set.frame_index[device]];
    PredictedFrame f;
    f.timestamp = set.timestamp;
    for (const Body& body : frame.bodies) {
      PredictedBody b;
      b.id = body.id;
      for (int j = 0; j < kNumJoints; ++j) {
        b.position_mm[j] =
            (master_color_from_device_depth * body.joints[j].position_mm.cast<double>()).cast<float>();
        b.confidence[j] = body.joints[j].confidence;
      }
      f.bodies.push_back(b);
    }
    out.push_back(std::move(f));
  }
  return out;
}

double MeanOr(const PeopleEvaluation& e, double fallback) { return e.overall.mean_mm.value_or(fallback); }

StatusOr<ScenarioAccuracy> RunScenario(const AccuracyScenario& scenario,
                                       const AccuracySuiteOptions& options) {
  ScenarioAccuracy out;
  out.name = scenario.name;
  out.description = scenario.description;
  out.duration_s = scenario.simulation.duration_s;
  out.num_devices = scenario.simulation.rig.num_devices;
  out.num_people = static_cast<int>(scenario.simulation.people.size());
  const SimulationResult sim = Simulate(scenario.simulation);
  for (const DeviceStream& s : sim.streams) out.serials.push_back(s.info.serial);

  // Truth swaps per device (bodies the simulator reported mirrored).
  out.truth_swapped_bodies.assign(sim.streams.size(), 0);
  for (const TruthSample& sample : sim.truth.samples) {
    for (std::size_t d = 0; d < sample.devices.size(); ++d) {
      if (sample.devices[d].dropped) continue;
      for (const PersonFrameLabel& person : sample.devices[d].people) {
        if (person.tracked && person.swapped) ++out.truth_swapped_bodies[d];
      }
    }
  }

  StatusOr<CalibrateSessionResult> calibration = CalibrateSession(sim.streams, options.calibrate);
  if (!calibration.ok()) return calibration.status().WithPrefix("scenario " + scenario.name + ": calibrate");
  const RigCalibration& rig = calibration->rig;
  for (std::size_t d = 0; d < sim.streams.size(); ++d) {
    out.calibration_error.push_back(ComputeExtrinsicError(
        rig.devices[d].master_depth_from_device_depth, sim.truth.devices[d].master_depth_from_device_depth));
    out.depth_offset_mm.push_back(rig.devices[d].depth_offset_mm);
    out.true_depth_offset_mm.push_back(sim.truth.devices[d].depth_offset_mm);
  }

  const std::vector<TruthPeopleSample> truth =
      TruthPeopleSamples(sim.truth, sim.streams[0].info.depth_delay_off_color_us);

  // The rig as it truly is: the simulator's transforms, no depth offsets removed (the trackers' ray biases
  // stay in the joints) — what fusion would give with a perfect extrinsic calibration.
  RigCalibration true_rig = rig;
  for (std::size_t d = 0; d < true_rig.devices.size(); ++d) {
    true_rig.devices[d].master_depth_from_device_depth = sim.truth.devices[d].master_depth_from_device_depth;
    true_rig.devices[d].depth_offset_mm = 0.0;
    true_rig.devices[d].depth_offset_sigma_mm = 0.0;
  }
  auto fuse =
      [&](FusionMethod method, bool filter, const RigCalibration& with_rig) -> StatusOr<FuseSessionResult> {
    FuseSessionOptions fuse_options = options.fuse;
    fuse_options.sync = options.calibrate.sync;
    fuse_options.fusion.method = method;
    fuse_options.filter.enabled = fuse_options.filter.enabled && filter;
    StatusOr<FuseSessionResult> result = FuseSession(sim.streams, with_rig, fuse_options);
    if (!result.ok()) return result.status().WithPrefix("scenario " + scenario.name + ": fuse");
    return result;
  };
  KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult paper, fuse(FusionMethod::kPaper, false, rig));
  KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult robust, fuse(FusionMethod::kKinmocap, true, rig));
  KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult raw, fuse(FusionMethod::kKinmocap, false, rig));
  KINMOCAP_ASSIGN_OR_RETURN(FuseSessionResult with_true_rig, fuse(FusionMethod::kKinmocap, true, true_rig));

  // Best single device: lowest MPJPE among devices covering at least half the tracked frames.
  KINMOCAP_ASSIGN_OR_RETURN(const RigStreams placed, ApplyRig(sim.streams, rig));  // as fusion sees them
  const std::vector<DeviceStream>& corrected = placed.streams;
  const std::vector<Rigid3d>& transforms = placed.master_color_from_device_depth;
  const QualityOptions quality;
  for (const DeviceStream& stream : sim.streams) {  // as the trackers report them
    out.device_bone_cv.push_back(MeasureBoneLengthVariation(stream, quality).mean_cv);
  }
  std::optional<MethodAccuracy> best;
  for (std::size_t d = 0; d < sim.streams.size(); ++d) {
    PeopleEvaluation e =
        EvaluatePeople(DeviceAlone(corrected[d], static_cast<int>(d), robust.sync.result.sets, transforms[d]),
                       truth,
                       options.metrics);
    const double covered = e.person_frames_tracked > 0
                               ? 1.0 - static_cast<double>(e.missed_person_frames) / e.person_frames_tracked
                               : 0.0;
    if (covered < 0.5 || !e.overall.mean_mm) continue;
    if (!best || *e.overall.mean_mm < *best->evaluation.overall.mean_mm) {
      best =
          MethodAccuracy{"best device (" + std::string(d == 0 ? "master" : "sub" + std::to_string(d)) + ")",
                         e,
                         out.device_bone_cv[d]};
      out.best_device = sim.streams[d].info.serial;
    }
  }
  if (best) out.methods.push_back(*best);
  auto fused_method = [&](std::string name, const FuseSessionResult& result) {
    return MethodAccuracy{
        std::move(name),
        EvaluatePeople(PredictedFramesFromFused(result.fused.frames), truth, options.metrics),
        MeasureBoneLengthVariation(result.fused.frames, quality).mean_cv};
  };
  out.methods.push_back(fused_method("paper", paper));
  out.methods.push_back(fused_method("kinmocap", robust));
  out.methods.push_back(fused_method("kinmocap_raw", raw));
  out.methods.push_back(fused_method("kinmocap_true_rig", with_true_rig));
  out.swapped_bodies = robust.robust_stats.num_swapped;
  out.people_created = robust.robust_stats.num_people_created;

  // Goals.
  const PeopleEvaluation& k = out.Method("kinmocap")->evaluation;
  const PeopleEvaluation& p = out.Method("paper")->evaluation;
  const double k_mm = MeanOr(k, 1e9);
  if (scenario.name == "noiseless") {
    // On exact input the devices and the paper's rule (no filter) are exact too, so any smoothing loses
    // to them: the goal here is the filter's cost against the same fusion unfiltered (issue 13 item 5).
    const PeopleEvaluation& r = out.Method("kinmocap_raw")->evaluation;
    out.goals.push_back({"filter costs <= 1 mm on exact input",
                         k_mm - MeanOr(r, 0.0) <= 1.0,
                         Num(r.overall.mean_mm, 2) + " -> " + Num(k.overall.mean_mm, 2) + " mm"});
    out.goals.push_back({"no duplicated person",
                         k.duplicate_frames == 0,
                         std::to_string(k.duplicate_frames) + " frames with a duplicate"});
    return out;
  }
  out.goals.push_back({"kinmocap <= paper",
                       k_mm <= MeanOr(p, 1e9),
                       Num(k.overall.mean_mm, 1) + " vs " + Num(p.overall.mean_mm, 1) + " mm"});
  if (best) {
    const double b_mm = MeanOr(best->evaluation, 1e9);
    out.goals.push_back(
        {"kinmocap <= best device",
         k_mm <= b_mm,
         Num(k.overall.mean_mm, 1) + " vs " + Num(best->evaluation.overall.mean_mm, 1) + " mm"});
  }
  out.goals.push_back({"no duplicated person",
                       k.duplicate_frames == 0,
                       std::to_string(k.duplicate_frames) + " frames with a duplicate"});
  if (!out.device_bone_cv.empty()) {
    // Issue 13 items 4 and 5: fusion keeps the skeleton whole, with and without the filter.
    const double best_cv = *std::min_element(out.device_bone_cv.begin(), out.device_bone_cv.end());
    const double k_cv = out.Method("kinmocap")->bone_cv;
    const double r_cv = out.Method("kinmocap_raw")->bone_cv;
    out.goals.push_back({"bone-length CV <= best device's, unfiltered and filtered",
                         r_cv <= best_cv && k_cv <= best_cv,
                         Num(r_cv, 4) + " and " + Num(k_cv, 4) + " vs " + Num(best_cv, 4)});
  }
  // Issue 14 item 3: signed ISB angles against the truth's (published dual-Kinect vs Vicon: knee 11.9,
  // hip 15.1 degrees).
  const double worst_isb = std::max({k.hip_flexion_rmse_deg.value_or(1e9),
                                     k.hip_adduction_rmse_deg.value_or(1e9),
                                     k.knee_flexion_rmse_deg.value_or(1e9)});
  out.goals.push_back({"ISB hip and knee flexion, hip adduction RMSE <= 5 deg",
                       worst_isb <= 5.0,
                       Num(k.hip_flexion_rmse_deg, 1) + ", " + Num(k.hip_adduction_rmse_deg, 1) + ", " +
                           Num(k.knee_flexion_rmse_deg, 1) + " deg"});
  if (scenario.name == "turning") {
    out.goals.push_back({"kinmocap <= half of paper",
                         k_mm <= 0.5 * MeanOr(p, 1e9),
                         Num(k.overall.mean_mm, 1) + " vs " + Num(0.5 * MeanOr(p, 0.0), 1) + " mm"});
  }
  if (scenario.name == "crossing") {
    out.goals.push_back(
        {"zero identity switches", k.id_switches == 0, std::to_string(k.id_switches) + " switches"});
  }
  if (scenario.name == "standing") {
    const PeopleEvaluation& r = out.Method("kinmocap_raw")->evaluation;
    const double ratio =
        r.jitter_mm_per_frame2.value_or(0.0) / std::max(1e-9, k.jitter_mm_per_frame2.value_or(1e9));
    out.goals.push_back({"filter lowers jitter at rest >= 3x",
                         ratio >= 3.0,
                         Num(r.jitter_mm_per_frame2, 2) + " -> " + Num(k.jitter_mm_per_frame2, 2) +
                             " mm/frame^2 (" + Num(ratio, 1) + "x)"});
  }
  if (scenario.name == "fast_squats") {
    // Issue 13 item 5: on fast motion the filter costs neither accuracy nor bone lengths.
    const PeopleEvaluation& r = out.Method("kinmocap_raw")->evaluation;
    out.goals.push_back({"filter MPJPE <= unfiltered on fast motion",
                         k_mm <= MeanOr(r, 0.0),
                         Num(k.overall.mean_mm, 2) + " vs " + Num(r.overall.mean_mm, 2) + " mm"});
  }
  if (scenario.name == "walk_circle") {
    const PeopleEvaluation& r = out.Method("kinmocap_raw")->evaluation;
    const double frame_ms = 1000.0 / scenario.simulation.rig.fps;
    const double added = k.lag_ms.value_or(1e9) - r.lag_ms.value_or(0.0);
    out.goals.push_back({"filter lag < 1 frame at walking speed",
                         added < frame_ms,
                         Num(added, 1) + " ms added (frame " + Num(frame_ms, 1) + " ms)"});
  }
  return out;
}

}  // namespace

StatusOr<AccuracySuiteResult> RunAccuracySuite(
    const AccuracySuiteOptions& options, const std::function<void(const std::string&, int, int)>& progress) {
  options.Check();
  std::vector<AccuracyScenario> scenarios = AccuracyScenarios(options.small, options.cmu, options.seed);
  AccuracySuiteResult result;
  if (!options.cmu) result.notes.push_back("cmu_walk left out: no CMU BVH scenario given");
  if (!options.only.empty()) {
    std::vector<AccuracyScenario> chosen;
    for (const std::string& name : options.only) {
      const auto it =
          std::find_if(scenarios.begin(), scenarios.end(), [&](const auto& s) { return s.name == name; });
      if (it == scenarios.end()) {
        std::string known;
        for (const AccuracyScenario& s : scenarios) known += (known.empty() ? "" : ", ") + s.name;
        return InvalidArgumentError("unknown scenario '" + name + "' (known: " + known + ")");
      }
      chosen.push_back(*it);
    }
    scenarios = std::move(chosen);
  }
  if (options.systematic_errors) {
    for (AccuracyScenario& s : scenarios) {
      const bool enabled = s.simulation.noise.enabled;
      s.simulation.noise = SystematicTrackerNoise();
      s.simulation.noise.enabled = enabled;
    }
  }
  for (std::size_t i = 0; i < scenarios.size(); ++i) {
    if (progress) progress(scenarios[i].name, static_cast<int>(i), static_cast<int>(scenarios.size()));
    KINMOCAP_ASSIGN_OR_RETURN(ScenarioAccuracy s, RunScenario(scenarios[i], options));
    result.scenarios.push_back(std::move(s));
  }
  return result;
}

std::string FormatAccuracySuite(const AccuracySuiteResult& result) {
  std::ostringstream out;
  int passed = 0, total = 0;
  for (const ScenarioAccuracy& s : result.scenarios) {
    out << "== " << s.name << ": " << s.description << " (" << Num(s.duration_s, 0) << " s, " << s.num_devices
        << " devices, " << s.num_people << (s.num_people == 1 ? " person" : " people") << ")\n";
    out << "calibration error (joints):";
    for (std::size_t d = 1; d < s.calibration_error.size(); ++d) {
      out << " sub" << d << " " << Num(s.calibration_error[d].translation_mm, 1) << " mm / "
          << Num(s.calibration_error[d].rotation_deg, 2) << " deg";
    }
    out << "; depth offsets (true):";
    for (std::size_t d = 0; d < s.depth_offset_mm.size(); ++d) {
      out << " " << (d == 0 ? std::string("master") : "sub" + std::to_string(d)) << " "
          << Num(s.depth_offset_mm[d], 1) << " (" << Num(s.true_depth_offset_mm[d], 1) << ")";
    }
    out << " mm\n";
    char line[512];
    std::snprintf(line,
                  sizeof(line),
                  "%-20s %8s %6s %6s %6s %6s %6s %6s %7s %8s %5s %4s %6s %7s\n",
                  "method",
                  "MPJPE",
                  "torso",
                  "head",
                  "arms",
                  "hands",
                  "legs",
                  "feet",
                  "angle",
                  "jitter",
                  "idsw",
                  "dup",
                  "cover",
                  "boneCV");
    out << line;
    for (const MethodAccuracy& m : s.methods) {
      const PeopleEvaluation& e = m.evaluation;
      std::snprintf(line,
                    sizeof(line),
                    "%-20s %8s %6s %6s %6s %6s %6s %6s %7s %8s %5lld %4lld %5.1f%% %7.4f\n",
                    m.name.c_str(),
                    Num(e.overall.mean_mm, 1).c_str(),
                    Num(e.per_group[0].mean_mm, 1).c_str(),
                    Num(e.per_group[1].mean_mm, 1).c_str(),
                    Num(e.per_group[2].mean_mm, 1).c_str(),
                    Num(e.per_group[3].mean_mm, 1).c_str(),
                    Num(e.per_group[4].mean_mm, 1).c_str(),
                    Num(e.per_group[5].mean_mm, 1).c_str(),
                    Num(e.angle_rmse_deg, 1).c_str(),
                    Num(e.jitter_mm_per_frame2, 2).c_str(),
                    static_cast<long long>(e.id_switches),
                    static_cast<long long>(e.duplicate_frames),
                    100.0 * e.overall.coverage,
                    m.bone_cv);
      out << line;
    }
    out << "bone-length CV per device alone:";
    for (std::size_t d = 0; d < s.device_bone_cv.size(); ++d) {
      out << " " << (d == 0 ? "master" : "sub" + std::to_string(d)) << " " << Num(s.device_bone_cv[d], 4);
    }
    out << "\n";
    out << "swaps undone per device (truth mirrored):";
    for (std::size_t d = 0; d < s.swapped_bodies.size(); ++d) {
      out << " " << (d == 0 ? "master" : "sub" + std::to_string(d)) << " " << s.swapped_bodies[d] << " ("
          << (d < s.truth_swapped_bodies.size() ? s.truth_swapped_bodies[d] : 0) << ")";
    }
    out << "; people ids issued " << s.people_created << "\n";
    for (const GoalCheck& g : s.goals) {
      ++total;
      if (g.passed) ++passed;
      out << "  [" << (g.passed ? "pass" : "FAIL") << "] " << g.name << ": " << g.detail << "\n";
    }
    out << "\n";
  }
  for (const std::string& note : result.notes) out << "note: " << note << "\n";
  out << "goals: " << passed << "/" << total << " met\n";
  out << "(MPJPE and joint groups in mm, angle = RMSE of the paper's angles A-L in degrees, jitter = mean "
         "|second "
         "difference of the error| in mm/frame^2, idsw = identity switches, dup = frames with a duplicated "
         "person, "
         "cover = tracked joints evaluated, boneCV = mean coefficient of variation of the bone lengths over "
         "the "
         "MEDIUM joints)\n";
  return out.str();
}

namespace {

nlohmann::ordered_json StatsJson(const PositionErrorStats& s) {
  nlohmann::ordered_json j = {
      {"num_truth", s.num_truth}, {"num_evaluated", s.num_evaluated}, {"coverage", s.coverage}};
  j["mean_mm"] = s.mean_mm ? nlohmann::ordered_json(*s.mean_mm) : nlohmann::ordered_json(nullptr);
  j["rms_mm"] = s.rms_mm ? nlohmann::ordered_json(*s.rms_mm) : nlohmann::ordered_json(nullptr);
  j["max_mm"] = s.max_mm ? nlohmann::ordered_json(*s.max_mm) : nlohmann::ordered_json(nullptr);
  return j;
}
nlohmann::ordered_json Optional(const std::optional<double>& v) {
  return v ? nlohmann::ordered_json(*v) : nlohmann::ordered_json(nullptr);
}

}  // namespace

nlohmann::ordered_json AccuracySuiteToJson(const AccuracySuiteResult& result) {
  nlohmann::ordered_json scenarios = nlohmann::ordered_json::array();
  for (const ScenarioAccuracy& s : result.scenarios) {
    nlohmann::ordered_json methods = nlohmann::ordered_json::array();
    for (const MethodAccuracy& m : s.methods) {
      const PeopleEvaluation& e = m.evaluation;
      nlohmann::ordered_json groups = nlohmann::ordered_json::object();
      for (int g = 0; g < kNumJointGroups; ++g) {
        groups[std::string(JointGroupName(static_cast<JointGroup>(g)))] = StatsJson(e.per_group[g]);
      }
      methods.push_back({{"name", m.name},
                         {"frames", e.num_frames},
                         {"mpjpe", StatsJson(e.overall)},
                         {"joint_groups", groups},
                         {"angle_rmse_deg", Optional(e.angle_rmse_deg)},
                         {"hip_flexion_rmse_deg", Optional(e.hip_flexion_rmse_deg)},
                         {"hip_adduction_rmse_deg", Optional(e.hip_adduction_rmse_deg)},
                         {"knee_flexion_rmse_deg", Optional(e.knee_flexion_rmse_deg)},
                         {"angle_samples", e.angle_samples},
                         {"jitter_mm_per_frame2", Optional(e.jitter_mm_per_frame2)},
                         {"lag_ms", Optional(e.lag_ms)},
                         {"id_switches", e.id_switches},
                         {"duplicate_frames", e.duplicate_frames},
                         {"missed_person_frames", e.missed_person_frames},
                         {"unmatched_bodies", e.unmatched_bodies},
                         {"person_frames_tracked", e.person_frames_tracked},
                         {"bone_cv", m.bone_cv}});
    }
    nlohmann::ordered_json calibration = nlohmann::ordered_json::array();
    for (std::size_t d = 0; d < s.calibration_error.size(); ++d) {
      calibration.push_back({{"serial", s.serials[d]},
                             {"translation_mm", s.calibration_error[d].translation_mm},
                             {"rotation_deg", s.calibration_error[d].rotation_deg},
                             {"depth_offset_mm", s.depth_offset_mm[d]},
                             {"true_depth_offset_mm", s.true_depth_offset_mm[d]}});
    }
    nlohmann::ordered_json goals = nlohmann::ordered_json::array();
    for (const GoalCheck& g : s.goals)
      goals.push_back({{"name", g.name}, {"passed", g.passed}, {"detail", g.detail}});
    scenarios.push_back({{"name", s.name},
                         {"description", s.description},
                         {"duration_s", s.duration_s},
                         {"devices", s.num_devices},
                         {"people", s.num_people},
                         {"calibration_error", calibration},
                         {"best_device", s.best_device},
                         {"device_bone_cv", s.device_bone_cv},
                         {"methods", methods},
                         {"swapped_bodies", s.swapped_bodies},
                         {"truth_swapped_bodies", s.truth_swapped_bodies},
                         {"people_created", s.people_created},
                         {"goals", goals}});
  }
  return {{"version", 1},
          {"all_goals_met", result.AllGoalsMet()},
          {"scenarios", scenarios},
          {"notes", result.notes}};
}

}  // namespace kinmocap
