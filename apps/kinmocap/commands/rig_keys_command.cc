// `kinmocap rig-keys`: the keys of a secure rig (net/rig_keys.h), written as one new folder.
#include "kinmocap/io/file_util.h"
#include "kinmocap/io/output_set.h"
#include "kinmocap/net/dds_participant.h"
#include "kinmocap/net/rig_keys.h"

#include "commands/command_util.h"
#include "commands/commands.h"

#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <set>
#include <sys/stat.h>
#include <system_error>
#include <unistd.h>

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

Status SetMode(const fs::path& path, mode_t mode) {
  if (::chmod(path.c_str(), mode) != 0) {
    return InternalError("cannot set the mode of '" + path.string() + "': " + std::strerror(errno));
  }
  return Status::Ok();
}

// Writes `files` into `staging` (created, 0755; folders holding a private key 0700, the keys 0600).
Status WriteKeyFiles(const std::vector<RigKeyFile>& files, const fs::path& staging) {
  std::error_code error;
  fs::create_directory(staging, error);
  if (error) return InternalError("cannot create '" + staging.string() + "': " + error.message());
  for (const RigKeyFile& file : files) {
    const fs::path path = staging / file.path;
    if (!fs::exists(path.parent_path())) {
      fs::create_directories(path.parent_path(), error);
      if (error)
        return InternalError("cannot create '" + path.parent_path().string() + "': " + error.message());
    }
    if (file.secret) KINMOCAP_RETURN_IF_ERROR(SetMode(path.parent_path(), 0700));
    // A key is 0600 from its first byte: written under a umask that keeps everyone else out.
    const mode_t old_mask = ::umask(file.secret ? 077 : 022);
    const Status written = WriteFileAtomically(path, file.contents);
    ::umask(old_mask);
    KINMOCAP_RETURN_IF_ERROR(written);
    KINMOCAP_RETURN_IF_ERROR(SetMode(path, file.secret ? 0600 : 0644));
  }
  return Status::Ok();
}

}  // namespace

Status RunRigKeysImpl(const RigKeysCommandOptions& command, std::ostream& out) {
  RigKeysOptions options;
  options.rig = command.rig;
  options.nodes = command.nodes;
  options.server = command.server;
  options.readers = command.readers;
  options.identity_days = command.days;
  options.ca_days = command.ca_days;
  if (!ValidRigName(options.rig)) {
    return InvalidArgumentError("--rig: '" + options.rig +
                                "' is not a rig name ([A-Za-z][A-Za-z0-9_]{0,31})");
  }
  // The identities in the flags' terms (Check() says the same in the options' terms).
  std::set<std::string> names;
  const auto check_name = [&](const std::string& name, const char* flag) -> Status {
    if (!ValidIdentityName(name)) {
      return InvalidArgumentError(
          std::string(flag) + ": '" + name +
          "' is not an identity name (1-64 characters of A-Z a-z 0-9 _ . -, not "
          "starting with '.', not one of the keys folder's own names: ca, identity_ca.pem, "
          "permissions_ca.pem, governance.p7s, rig-keys.json)");
    }
    if (!names.insert(name).second) {
      return InvalidArgumentError(std::string(flag) + ": '" + name + "' names two identities of the rig");
    }
    return Status::Ok();
  };
  for (const std::string& node : options.nodes) KINMOCAP_RETURN_IF_ERROR(check_name(node, "--nodes"));
  KINMOCAP_RETURN_IF_ERROR(check_name(options.server, "--server"));
  for (const std::string& reader : options.readers) KINMOCAP_RETURN_IF_ERROR(check_name(reader, "--readers"));
  if (command.days < 1 || command.days > command.ca_days || command.ca_days > 36500) {
    return InvalidArgumentError("--days must be in [1, --ca-days], --ca-days in [1, 36500]");
  }
  KINMOCAP_RETURN_IF_ERROR(internal::Guard("rig-keys", [&] {
    options.Check();
    return Status::Ok();
  }));
  const fs::path folder = command.out.lexically_normal();
  const std::string folder_name = folder.string();
  std::error_code error;
  if (fs::exists(fs::symlink_status(folder, error))) {
    return FailedPreconditionError("--out '" + folder_name +
                                   "' exists: rig-keys never replaces keys (a rig's nodes would no longer be "
                                   "recognized); name a new folder");
  }
  const fs::path parent = folder.has_parent_path() ? folder.parent_path() : fs::path(".");
  if (!fs::is_directory(parent, error)) {
    const std::string parent_name = parent.string();
    return NotFoundError("--out: '" + parent_name +
                         "' is not a folder (the keys folder's parent must exist)");
  }
  KINMOCAP_ASSIGN_OR_RETURN(const std::vector<RigKeyFile> files,
                            MakeRigKeys(options, static_cast<std::int64_t>(std::time(nullptr))));

  // Complete or not at all: written beside the final folder, then renamed into place.
  const fs::path staging = parent / (std::string(kStagingFolderPrefix) + folder.filename().string() + "-" +
                                     std::to_string(::getpid()));
  const int cleanup = RegisterCleanupPath(staging);
  Status status = WriteKeyFiles(files, staging);
  if (status.ok() && ::rename(staging.c_str(), folder.c_str()) != 0) {
    status = InternalError("cannot rename '" + staging.string() + "' to '" + folder.string() +
                           "': " + std::strerror(errno));
  }
  if (!status.ok()) fs::remove_all(staging, error);
  UnregisterCleanupPath(cleanup);
  KINMOCAP_RETURN_IF_ERROR(status);

  out << "keys of rig " << options.rig << " in " << folder.string() << "/ (ECDSA P-256, DDS Security 1.1):\n"
      << "  on every PC:      identity_ca.pem  permissions_ca.pem  governance.p7s\n";
  const auto identity_line = [&](const std::string& name, const char* role) {
    out << "  on " << name << "'s PC only: " << name << "/ (identity.pem, identity.key, permissions.p7s)  "
        << role << ", valid " << command.days << " days\n";
  };
  for (const std::string& node : options.nodes) identity_line(node, "node");
  identity_line(options.server, "server");
  for (const std::string& reader : options.readers) identity_line(reader, "reader of the fused topic");
  out << "  nowhere on the rig: ca/ (the CAs' private keys: they make and sign new identities)\n"
      << "run: kinmocap node --rig " << options.rig << " --name " << options.nodes.front() << " --keys "
      << folder.string() << " ...   and: kinmocap serve --rig " << options.rig << " --keys "
      << folder.string() << " ...\n";
  return Status::Ok();
}

}  // namespace kinmocap
