// `kinmocap export`: a fused stream as files animation and biomechanics tools load (BVH, FBX, TRC, MOT, C3D),
// in a world frame with gravity up (docs/formats.md "Exports").
#include "kinmocap/io/bvh_writer.h"
#include "kinmocap/io/c3d.h"
#include "kinmocap/io/calibration_file.h"
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/mot_writer.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/trc_writer.h"
#include "kinmocap/kinematics/clinical_angles.h"
#include "kinmocap/kinematics/skeleton_fit.h"

#include "commands/blender_fbx.h"
#include "commands/command_util.h"
#include "commands/commands.h"
#include "commands/world_frame_choice.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::Fixed;
using internal::FolderOf;
namespace fs = std::filesystem;

std::string Mm(double value) { return Fixed(value, 1) + " mm"; }
std::string Hz(double value) { return Fixed(value, 2) + " Hz"; }

// World (Z up, X forward) -> the file's axes. BVH: Y up (x_bvh = y_w, y_bvh = z_w, z_bvh = x_w);
// "y": OpenSim's X forward, Y up, Z right (x_w, z_w, -y_w); "z": the world itself.
Eigen::Matrix3d FileFromWorld(const std::string& up, bool bvh) {
  Eigen::Matrix3d m;
  if (bvh) {
    m << 0, 1, 0, 0, 0, 1, 1, 0, 0;
  } else if (up == "y") {
    m << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  } else {
    m.setIdentity();
  }
  return m;
}

struct PersonTake {
  std::vector<SkeletonTargets> targets;                 // one per output frame, at the session's frame rate
  std::vector<std::array<float, kNumJoints>> sigma_mm;  // the fused 1-sigma (0: unknown)
  std::vector<std::array<std::uint32_t, kNumJoints>> devices;  // contributing devices (bit d)
  int frames_observed = 0;
};

// The session's frame period: the median step between consecutive sets (µs).
StatusOr<double> FramePeriodUs(const FusedSession& session) {
  std::vector<double> steps;
  for (std::size_t f = 1; f < session.frames.size(); ++f) {
    steps.push_back(
        static_cast<double>((session.frames[f].timestamp - session.frames[f - 1].timestamp).count()));
  }
  if (steps.empty()) return InvalidArgumentError("the fused stream has fewer than 2 frames");
  std::nth_element(steps.begin(), steps.begin() + static_cast<std::ptrdiff_t>(steps.size() / 2), steps.end());
  const double period = steps[steps.size() / 2];
  if (!(period > 0.0)) return InvalidArgumentError("the fused stream's frame times do not increase");
  return period;
}

// Each person's frames on the session's time grid, in the file's axes: a set where the person is absent
// (or a dropped set) keeps the previous pose.
std::map<std::uint32_t, PersonTake> PeopleOnGrid(const FusedSession& session,
                                                 double period_us,
                                                 const Rigid3d& file_from_master_color) {
  std::map<std::uint32_t, std::map<long long, const FusedBody*>> by_person;
  const auto t0 = session.frames.front().timestamp;
  for (const FusedFrame& frame : session.frames) {
    const long long index = std::llround(static_cast<double>((frame.timestamp - t0).count()) / period_us);
    for (const FusedBody& body : frame.bodies) by_person[body.person_id][index] = &body;
  }
  std::map<std::uint32_t, PersonTake> people;
  for (const auto& [id, frames] : by_person) {
    PersonTake& take = people[id];
    const long long first = frames.begin()->first;
    const long long last = frames.rbegin()->first;
    for (long long index = first; index <= last; ++index) {
      SkeletonTargets targets;
      std::array<float, kNumJoints> sigma{};
      std::array<std::uint32_t, kNumJoints> devices{};
      const auto it = frames.find(index);
      if (it != frames.end()) {
        for (int j = 0; j < kNumJoints; ++j) {
          const FusedJoint& joint = it->second->joints[j];
          const Eigen::Vector3d p = joint.position_mm.cast<double>();
          targets.observed[j] = joint.confidence >= Confidence::kLow && p.allFinite();
          if (targets.observed[j]) targets.position_mm[j] = file_from_master_color * p;
          sigma[j] = std::isfinite(joint.sigma_mm) ? joint.sigma_mm : 0.0f;
          devices[j] = joint.contributing_devices;
        }
        ++take.frames_observed;
      }
      take.targets.push_back(targets);
      take.sigma_mm.push_back(sigma);
      take.devices.push_back(devices);
    }
  }
  return people;
}

fs::path PersonPath(const fs::path& out, std::uint32_t id, bool several) {
  if (!several) return out;
  return out.parent_path() /
         (out.stem().string() + "_person" + std::to_string(id) + out.extension().string());
}

}  // namespace

Status RunExportImpl(const ExportCommandOptions& command, std::ostream& out) {
  static const std::set<std::string> kFormats = {"bvh", "fbx", "trc", "mot", "c3d", "csv"};
  if (!kFormats.contains(command.format)) {
    return InvalidArgumentError("--format '" + command.format + "': expected bvh, fbx, trc, mot, c3d or csv");
  }
  if (!command.up.empty() && command.up != "y" && command.up != "z") {
    return InvalidArgumentError("--up '" + command.up + "': expected y or z");
  }
  const std::optional<BvhLengthUnit> unit = BvhLengthUnitFromName(command.bvh_units);
  if (!unit) return InvalidArgumentError("--bvh-units '" + command.bvh_units + "': expected mm, cm or m");
  const bool bvh = command.format == "bvh" || command.format == "fbx";  // FBX is made from the BVH
  // Default axes: Y up for BVH and TRC (animation, OpenSim), Z up for C3D (Visual3D, Vicon, Qualisys) and CSV
  // (kinmocap's world frame).
  const std::string up =
      !command.up.empty() ? command.up : (command.format == "c3d" || command.format == "csv" ? "z" : "y");
  if (bvh && up != "y") return InvalidArgumentError("--up z: BVH and FBX files are Y up by convention");

  std::vector<fs::path> inputs = {command.fused};
  if (!command.calib.empty()) inputs.push_back(command.calib);
  std::vector<std::string> warnings;
  KINMOCAP_ASSIGN_OR_RETURN(FusedSession session,
                            ReadFusedStream(command.fused, {command.strict}, &warnings));
  for (const std::string& warning : warnings) spdlog::warn("{}", warning);
  KINMOCAP_ASSIGN_OR_RETURN(const double period_us, FramePeriodUs(session));

  std::optional<RigCalibration> rig;
  if (!command.calib.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(rig, ReadRigCalibration(command.calib));
  }
  const internal::ChosenWorldFrame frame = internal::ChooseWorldFrame(rig, command.calib, session, "export");
  if (frame.fallback) spdlog::warn("export: {}", frame.note);
  const Rigid3d& world_from_master_color = frame.world_from_master_color;
  const Rigid3d file_from_master_color =
      Rigid3d::FromRotationMatrix(FileFromWorld(up, bvh), Eigen::Vector3d::Zero()) * world_from_master_color;

  std::map<std::uint32_t, PersonTake> people = PeopleOnGrid(session, period_us, file_from_master_color);
  if (command.person) {
    const auto it = people.find(*command.person);
    if (it == people.end()) {
      return InvalidArgumentError("--person " + std::to_string(*command.person) + ": no such person in '" +
                                  command.fused.string() + "'");
    }
    PersonTake only = std::move(it->second);
    people.clear();
    people.emplace(*command.person, std::move(only));
  }
  if (people.empty()) {
    return InvalidArgumentError(
        std::string("'").append(command.fused.string()).append("' has no bodies to export"));
  }
  const bool several = people.size() > 1;
  std::vector<fs::path> outputs;
  for (const auto& [id, take] : people) outputs.push_back(PersonPath(command.out, id, several));
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs(outputs, inputs));

  KINMOCAP_ASSIGN_OR_RETURN(OutputSet files, OutputSet::Begin(FolderOf(command.out), inputs));
  const double rate_hz = 1e6 / period_us;
  for (const auto& [id, take] : people) {
    const fs::path path = PersonPath(command.out, id, several);
    const fs::path staged = files.Staged(path.filename());
    if (bvh) {
      StatusOr<SkeletonAnimation> fitted = FitSkeletonAnimation(take.targets, {});
      if (!fitted.ok()) {
        return fitted.status().WithPrefix(command.fused.string() + ": person " + std::to_string(id));
      }
      const SkeletonAnimation& animation = *fitted;
      const BvhWriteOptions bvh_options{.frame_time_s = period_us * 1e-6, .length_unit = *unit};
      if (command.format == "fbx") {
        KINMOCAP_RETURN_IF_ERROR(ConvertBvhToFbx(
            BvhToText(animation, bvh_options), MillimetresPerUnit(*unit) / 1000.0, staged, command.blender));
      } else {
        KINMOCAP_RETURN_IF_ERROR(WriteBvhFile(staged, animation, bvh_options));
      }
      const SkeletonFitResidual residual = MeasureSkeletonFit(animation, take.targets);
      const int worst = static_cast<int>(std::max_element(residual.rms_mm.begin(), residual.rms_mm.end()) -
                                         residual.rms_mm.begin());
      out << "wrote " << path.string() << ": person " << id << ", " << take.targets.size() << " frames at "
          << Hz(rate_hz) << " (" << take.frames_observed
          << " observed), bone lengths fixed (median over the take); "
          << "fixed bones move the joints by " << Mm(residual.overall_rms_mm) << " RMS, "
          << Mm(residual.overall_max_mm) << " at most (" << JointName(AllJoints()[worst]) << " the most)\n";
    } else if (command.format == "c3d") {
      C3dWriteInput c3d;
      c3d.point_rate_hz = rate_hz;
      for (JointId joint : AllJoints()) c3d.point_labels.emplace_back(JointName(joint));
      for (std::size_t f = 0; f < take.targets.size(); ++f) {
        for (int j = 0; j < kNumJoints; ++j) {
          C3dPoint point;
          if (take.targets[f].observed[j]) {
            point.position = {static_cast<float>(take.targets[f].position_mm[j].x()),
                              static_cast<float>(take.targets[f].position_mm[j].y()),
                              static_cast<float>(take.targets[f].position_mm[j].z())};
            point.residual = take.sigma_mm[f][j];  // kinmocap's 1-sigma, mm (0 when unknown)
            point.camera_mask = static_cast<std::uint8_t>(take.devices[f][j] & 0x7Fu);  // devices 0..6
          }
          c3d.points.push_back(point);
        }
      }
      KINMOCAP_RETURN_IF_ERROR(WriteC3dFile(staged, c3d));
      out << "wrote " << path.string() << ": person " << id << ", " << take.targets.size() << " frames at "
          << Hz(rate_hz) << ", 32 joints as points (mm, " << (up == "y" ? "Y up" : "Z up")
          << ", residual = kinmocap's 1-sigma)\n";
    } else if (command.format == "mot") {
      MotData mot;
      mot.name = "kinmocap clinical joint angles (ISB), person " + std::to_string(id);
      for (int k = 0; k < kNumClinicalAngles; ++k) {
        mot.column_names.emplace_back(ClinicalAngleName(static_cast<ClinicalAngle>(k)));
      }
      for (std::size_t f = 0; f < take.targets.size(); ++f) {
        mot.time_s.push_back(static_cast<double>(f) * period_us * 1e-6);
        const ClinicalAngles angles =
            ComputeClinicalAngles(take.targets[f].position_mm, take.targets[f].observed);
        mot.rows.emplace_back(angles.begin(), angles.end());
      }
      KINMOCAP_RETURN_IF_ERROR(WriteMotFile(staged, mot));
      out << "wrote " << path.string() << ": person " << id << ", " << mot.rows.size() << " frames at "
          << Hz(rate_hz) << ", " << kNumClinicalAngles << " ISB joint angles (degrees)\n";
    } else {
      TrcData trc;
      trc.rate_hz = rate_hz;
      for (JointId joint : AllJoints()) trc.marker_names.emplace_back(JointName(joint));
      for (const SkeletonTargets& targets : take.targets) {
        std::vector<std::optional<Eigen::Vector3d>> markers(kNumJoints);
        for (int j = 0; j < kNumJoints; ++j) {
          if (targets.observed[j]) markers[j] = targets.position_mm[j];
        }
        trc.frames.push_back(std::move(markers));
      }
      const bool csv = command.format == "csv";
      KINMOCAP_RETURN_IF_ERROR(csv ? WriteMarkersCsvFile(staged, trc) : WriteTrcFile(staged, trc));
      out << "wrote " << path.string() << ": person " << id << ", " << trc.frames.size() << " frames at "
          << Hz(rate_hz) << ", 32 joints " << (csv ? "as x, y, z columns" : "as markers") << " (mm, "
          << (up == "y" ? "Y up, OpenSim's axes" : "Z up") << ")\n";
    }
  }
  KINMOCAP_RETURN_IF_ERROR(files.Commit());
  out << "frame: " << frame.note << "\n";
  return Status::Ok();
}

}  // namespace kinmocap
