#include "kinmocap/io/file_util.h"
#include "kinmocap/io/fused_stream.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/io/tables.h"
#include "kinmocap/kinematics/joint_angles.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <spdlog/spdlog.h>

namespace kinmocap {
namespace {

using internal::CheckOutputs;
using internal::FolderOf;
namespace fs = std::filesystem;

}  // namespace

Status RunAnglesImpl(const AnglesCommandOptions& command, std::ostream& out) {
  KINMOCAP_RETURN_IF_ERROR(CheckOutputs({command.out}, {command.fused}));
  // Streamed: one fused frame in memory at a time, rows written as they come.
  std::vector<std::string> warnings;
  KINMOCAP_ASSIGN_OR_RETURN(FusedStreamReader reader,
                            FusedStreamReader::Open(command.fused, {command.strict}, &warnings));
  for (const std::string& warning : warnings) spdlog::warn("{}", warning);
  KINMOCAP_ASSIGN_OR_RETURN(OutputSet outputs, OutputSet::Begin(FolderOf(command.out), {command.fused}));
  KINMOCAP_ASSIGN_OR_RETURN(BufferedFileWriter file,
                            BufferedFileWriter::Open(outputs.Staged(command.out.filename())));
  *file.text() = AnglesCsvHeader();
  std::size_t rows = 0;
  FusedFrame frame;
  while (true) {
    KINMOCAP_ASSIGN_OR_RETURN(const bool more, reader.Next(&frame));
    if (!more) break;
    for (const FusedBody& body : frame.bodies) {
      AppendAngleRow(
          {frame.timestamp, body.person_id, ComputeJointAngles(body), ComputeClinicalAnglesOf(body)},
          file.text());
      ++rows;
    }
    KINMOCAP_RETURN_IF_ERROR(file.Flush());
  }
  KINMOCAP_RETURN_IF_ERROR(file.Commit());
  KINMOCAP_RETURN_IF_ERROR(outputs.Commit());
  out << "wrote " << rows << " rows of angles A-L to " << command.out.string() << "\n";
  return Status::Ok();
}

}  // namespace kinmocap
