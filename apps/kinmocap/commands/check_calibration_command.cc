#include "kinmocap/io/calibration_file.h"
#include "kinmocap/pipeline/calibration_takes.h"

#include "commands/command_util.h"
#include "commands/commands.h"

namespace kinmocap {

using internal::ExpandTakeArguments;
using internal::Fixed;
using internal::Guard;
using internal::MakeSyncOptions;
namespace fs = std::filesystem;

Status RunCheckCalibrationImpl(const CheckCalibrationCommandOptions& command,
                               std::ostream& out,
                               bool* moved) {
  if (moved != nullptr) *moved = false;
  std::vector<std::vector<fs::path>> takes;
  KINMOCAP_RETURN_IF_ERROR(ExpandTakeArguments(command.streams, &takes));
  if (takes.size() != 1) {
    return InvalidArgumentError("check-calibration checks one take at a time, got " +
                                std::to_string(takes.size()) + " take folders");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const RigCalibration rig, ReadRigCalibration(command.calib));
  KINMOCAP_ASSIGN_OR_RETURN(SessionSources sources, OpenSessionSources(takes[0], {command.strict}));
  {
    std::vector<const DeviceInfo*> infos;
    for (const auto& source : sources.sources) infos.push_back(&source->info());
    const Status matched = DeviceJointMaps(rig, infos).status();
    if (!matched.ok()) return matched.WithPrefix(command.calib.string());
  }
  KINMOCAP_ASSIGN_OR_RETURN(const SessionSyncOptions sync, MakeSyncOptions(command.sync));
  CalibrationCheckOptions options;
  options.joints.random_seed = command.random_seed;
  options.random_seed = command.random_seed;
  options.systematic_translation_mm = command.systematic_translation_mm;
  options.systematic_rotation_deg = command.systematic_rotation_deg;
  options.significance_sigmas = command.significance_sigmas;
  options.joint_significance_sigmas = command.joint_significance_sigmas;
  options.min_translation_change_mm = command.min_translation_change_mm;
  options.min_rotation_change_deg = command.min_rotation_change_deg;
  return Guard("check-calibration", [&]() -> Status {
    std::string note;
    KINMOCAP_ASSIGN_OR_RETURN(const CalibrationCheckResult check,
                              CheckCalibrationSources(sources, rig, sync, options, &note));
    out << "rig " << command.calib.string() << " against this take: systematic floor "
        << Fixed(options.systematic_translation_mm, 1) << " mm / "
        << Fixed(options.systematic_rotation_deg, 2)
        << " deg, moved when a difference is >= " << Fixed(options.significance_sigmas, 1)
        << " sigma and >= " << Fixed(options.min_translation_change_mm, 1) << " mm / "
        << Fixed(options.min_rotation_change_deg, 2)
        << " deg, or both together >= " << Fixed(options.joint_significance_sigmas, 1) << " sigma\n";
    out << check.Report();
    if (!note.empty()) out << "long take: " << note << "\n";
    int count = 0;
    for (const DeviceCalibrationCheck& device : check.devices) count += device.moved ? 1 : 0;
    if (count == 0) {
      out << "all " << check.devices.size() << " subordinates agree with the rig\n";
    } else {
      out << count << " of " << check.devices.size()
          << " subordinates moved: calibrate the rig again (kinmocap calibrate); every subordinate moved "
             "can also mean that the master moved\n";
    }
    if (moved != nullptr) *moved = check.any_moved;
    return Status::Ok();
  });
}

}  // namespace kinmocap
