#include "commands/blender_fbx.h"

#include "kinmocap/io/file_util.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <fstream>
#include <spawn.h>
#include <sstream>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

extern char** environ;

namespace kinmocap {
namespace {

namespace fs = std::filesystem;

// Run by Blender as: blender -b --factory-startup --python-exit-code 1 --python SCRIPT -- IN.bvh OUT.fbx
// SCALE
constexpr char kScript[] = R"PY(
import builtins
import sys

import bpy

source, target, scale = sys.argv[sys.argv.index("--") + 1:][:3]
# Debian's Blender 3.4 runs Python 3.11, whose open() rejects the 'rU' mode its BVH importer uses:
# drop the 'U' (universal newlines are the default) for the importer's call only.
real_open = builtins.open


def open_without_u(file, mode="r", *args, **kwargs):
    if isinstance(mode, str) and "U" in mode:
        mode = mode.replace("U", "") or "r"
    return real_open(file, mode, *args, **kwargs)


builtins.open = open_without_u
try:
    result = bpy.ops.import_anim.bvh(filepath=source, target="ARMATURE", global_scale=float(scale), frame_start=1,
                                     use_fps_scale=False, update_scene_fps=True, update_scene_duration=True,
                                     use_cyclic=False, rotate_mode="NATIVE", axis_forward="-Z", axis_up="Y")
finally:
    builtins.open = real_open
if "FINISHED" not in result:
    raise RuntimeError("kinmocap-fbx: error: Blender's BVH importer failed")
armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
if len(armatures) != 1:
    raise RuntimeError("kinmocap-fbx: error: expected one armature, found %d" % len(armatures))
armature = armatures[0]
armature.name = "kinmocap"
keys = sorted({key.co[0] for curve in armature.animation_data.action.fcurves for key in curve.keyframe_points})
scene = bpy.context.scene
scene.frame_start = int(round(keys[0]))
scene.frame_end = int(round(keys[-1]))
scene.frame_set(scene.frame_start)
result = bpy.ops.export_scene.fbx(filepath=target, object_types={"ARMATURE"}, use_selection=False, bake_anim=True,
                                  bake_anim_use_all_bones=True, bake_anim_use_nla_strips=False,
                                  bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True,
                                  bake_anim_step=1.0, bake_anim_simplify_factor=0.0, add_leaf_bones=False,
                                  axis_forward="-Z", axis_up="Y", apply_unit_scale=True,
                                  apply_scale_options="FBX_SCALE_UNITS")
if "FINISHED" not in result:
    raise RuntimeError("kinmocap-fbx: error: Blender's FBX exporter failed")
print("kinmocap-fbx: %d bones, frames %d-%d -> %s" % (len(armature.data.bones), scene.frame_start, scene.frame_end,
                                                   target))
)PY";

// The last line of the log that names an error, else its last line.
std::string LastErrorLine(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last, error;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    last = line;
    if (line.find("rror") != std::string::npos) error = line;
  }
  return error.empty() ? last : error;
}

class TemporaryFolder {
 public:
  StatusOr<fs::path> Create() {
    std::string pattern = (fs::temp_directory_path() / "kinmocap-fbx-XXXXXX").string();
    if (mkdtemp(pattern.data()) == nullptr) {
      return UnavailableError("cannot make a temporary folder for Blender: " +
                              std::string(std::strerror(errno)));
    }
    path_ = pattern;
    return path_;
  }
  ~TemporaryFolder() {
    std::error_code ignored;
    if (!path_.empty()) fs::remove_all(path_, ignored);
  }

 private:
  fs::path path_;
};

}  // namespace

Status ConvertBvhToFbx(std::string_view bvh_text,
                       double metres_per_unit,
                       const fs::path& fbx,
                       const std::string& blender) {
  TemporaryFolder folder;
  KINMOCAP_ASSIGN_OR_RETURN(const fs::path dir, folder.Create());
  const fs::path bvh = dir / "take.bvh";
  const fs::path script = dir / "bvh_to_fbx.py";
  const fs::path log = dir / "blender.log";
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(bvh, bvh_text));
  KINMOCAP_RETURN_IF_ERROR(WriteFileAtomically(script, kScript));
  std::ostringstream scale;
  scale.precision(17);
  scale << metres_per_unit;
  std::vector<std::string> args = {blender,
                                   "-b",
                                   "--factory-startup",
                                   "--python-exit-code",
                                   "1",
                                   "--python",
                                   script.string(),
                                   "--",
                                   bvh.string(),
                                   fbx.string(),
                                   scale.str()};
  std::vector<char*> argv;
  for (std::string& arg : args) argv.push_back(arg.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawnp(&pid, blender.c_str(), &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) {
    return UnavailableError(
        "--format fbx needs Blender: cannot run '" + blender + "' (" + std::strerror(spawned) +
        "); install it (Debian: apt-get install blender, or scripts/install-deps) or give "
        "--blender PATH");
  }
  int wait_status = 0;
  while (waitpid(pid, &wait_status, 0) < 0) {
    if (errno != EINTR) return InternalError("waiting for Blender: " + std::string(std::strerror(errno)));
  }
  if (!WIFEXITED(wait_status) || WEXITSTATUS(wait_status) != 0 || !fs::is_regular_file(fbx)) {
    return InternalError("Blender could not convert the BVH to FBX: " + LastErrorLine(log));
  }
  return Status::Ok();
}

}  // namespace kinmocap
