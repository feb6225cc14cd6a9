#include "kinmocap/io/body_stream.h"
#include "kinmocap/io/device_sidecar.h"
#include "kinmocap/io/mkv_reader.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/pipeline/session.h"

#include "commands/command_util.h"
#include "commands/commands.h"

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::FolderOf;
namespace fs = std::filesystem;

}  // namespace

Status RunImportImpl(const ImportCommandOptions& command, std::ostream& out) {
  std::vector<fs::path> inputs = {
      command.input, command.recording, command.sidecar, DeviceSidecarPathFor(command.input)};
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, inputs));
  KINMOCAP_ASSIGN_OR_RETURN(DeviceStream stream, LoadDeviceStream(command.input, {command.strict}));
  if (!command.recording.empty()) {
    KINMOCAP_ASSIGN_OR_RETURN(std::unique_ptr<MkvReader> reader, MkvReader::Open(command.recording));
    const DeviceInfo recorded = ToDeviceInfo(reader->info());
    stream.info.serial = recorded.serial.empty() ? stream.info.serial : recorded.serial;
    stream.info.role = recorded.role;
    stream.info.subordinate_delay_off_master_us = recorded.subordinate_delay_off_master_us;
    stream.info.depth_delay_off_color_us = recorded.depth_delay_off_color_us;
    stream.info.depth_mode = recorded.depth_mode;
    stream.info.color_resolution = recorded.color_resolution;
    if (recorded.calibration) stream.info.calibration = recorded.calibration;
    stream.info.notes.push_back("device metadata from " + command.recording.string());
    if (!reader->info().calibration_error.empty()) {
      stream.info.notes.push_back(
          "warning: " + command.recording.string() + ": " + reader->info().calibration_error +
          "; the stream has no factory calibration from the recording (give --sidecar "
          "with factory_calibration_file)");
    }
  }
  if (!command.sidecar.empty()) KINMOCAP_RETURN_IF_ERROR(ApplySidecar(command.sidecar, &stream.info));
  for (BodyFrame& frame : stream.frames) frame.device_index = 0;
  KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), inputs));
  KINMOCAP_RETURN_IF_ERROR(WriteBodyStream(outputs.Staged(command.out.filename()), stream));
  KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
  out << "imported " << stream.frames.size() << " frames of device " << stream.info.serial << " ("
      << DeviceRoleName(stream.info.role) << ") from " << command.input.string() << " to "
      << command.out.string() << "\n";
  for (const std::string& note : stream.info.notes) {
    out << (note.rfind("warning: ", 0) == 0 ? "  " : "  note: ") << note << "\n";
  }
  return Status::Ok();
}

}  // namespace kinmocap
