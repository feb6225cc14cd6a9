"""Blender as an independent reader of BVH (and FBX) files: writes every joint's world position per frame.

Run headless (Debian 12's Blender 3.4.1, Python 3.11):
  blender -b --factory-startup --python-exit-code 1 --python tests/blender/bvh_positions.py -- \
      IN.bvh OUT.csv [--fbx OUT.fbx --fbx-positions OUT_FBX.csv]

1. Imports IN.bvh with Blender's own importer (bpy.ops.import_anim.bvh) and writes, for every BVH frame and
   every joint (and End Site), the world position to OUT.csv, in the layout of compare_positions.py: one row
   "frame,joint,x,y,z" per frame and joint, frame 0-based as in the file, End Sites as "<joint>/EndSite",
   positions in the BVH file's own axes and length units.
2. With --fbx: exports that armature with Blender's FBX exporter (bpy.ops.export_scene.fbx, animation baked
   on every frame, no simplification), imports OUT.fbx again (bpy.ops.import_scene.fbx) into an empty scene
   and writes the same CSV for it to OUT_FBX.csv. End Sites travel as FBX leaf bones ("<joint>_end"), except
   those no longer than 0.001 units (the importer gives their bones an invented tail, where the leaf goes).

How the numbers are made to mean the file's own coordinates (checked while running, not assumed):
- Axes: Blender is Z up, Y forward. Importing with axis_forward='Y', axis_up='Z' makes the importer's axis
  conversion the identity (BVH x, y, z = Blender x, y, z), and global_scale=1 keeps the file's units. The
  armature's world matrix is checked to be the identity. The FBX export and import use the same axes and
  scale 1 (FBX stores centimetres; the unit scale is applied on export and undone on import).
- Frames: the importer keeps an internal rest pose as its "frame 0" and skips it, so BVH frame i lands on
  scene frame frame_start + i (frame_start = 1 here); it then sets scene.frame_end = frame_start + N, one past
  the last key (and only ever extends frame_end, so short files keep 250). This script checks that the action
  spans exactly scene frames [1, N] and sets the scene range to that before baking the FBX. After the FBX
  import, BVH frame 0 is the first key of the imported action (checked: N keys, one frame apart).
- Rotation modes: rotate_mode='NATIVE' sets each pose bone's Euler order from the file's CHANNELS order; the
  script checks that against its own reading of the header.
- Positions: a joint is the head of its pose bone; an End Site is the rest point head + offset moved by the
  bone's deformation (pose matrix times the inverse rest matrix), which also holds for End Sites of zero length
  (where the importer has to invent a bone tail).
- Blender's importer places a joint with position channels at the channel values (minus nothing), i.e. it
  ignores OFFSET for such joints, while kinmocap (and the usual reading of BVH) adds the channels to the
  OFFSET. The two agree when such joints have a zero OFFSET (as CMU's root has); the script warns otherwise.

Any error: one line "bvh_positions: error: ..." on stderr and exit status 1.
"""

import builtins
import math
import os
import re
import sys

import bpy
from mathutils import Vector

PROG = "bvh_positions"
FRAME_START = 1  # scene frame of BVH frame 0 on import (the importer's frame_start; it clamps it to >= 1)


class Failure(Exception):
    pass


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    usage = "usage: blender -b --python bvh_positions.py -- IN.bvh OUT.csv [--fbx OUT.fbx --fbx-positions OUT.csv]"
    positional, options = [], {}
    i = 0
    while i < len(args):
        if args[i] in ("--fbx", "--fbx-positions"):
            if i + 1 >= len(args):
                raise Failure(f"{args[i]} needs a value; {usage}")
            options[args[i]] = args[i + 1]
            i += 2
        elif args[i].startswith("--"):
            raise Failure(f"unknown option {args[i]}; {usage}")
        else:
            positional.append(args[i])
            i += 1
    if len(positional) != 2:
        raise Failure(usage)
    if ("--fbx" in options) != ("--fbx-positions" in options):
        raise Failure("--fbx and --fbx-positions go together")
    return positional[0], positional[1], options.get("--fbx"), options.get("--fbx-positions")


def read_bvh_header(path):
    """The joints in file order: name, rotation channel letters ('ZYX'), OFFSET, has position channels,
    End Site offset or None. Only what the checks and the End Site rows need; Blender parses the motion."""
    joints, stack, frames = [], [], None
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = [line.split() for line in f]
    i = 0
    while i < len(lines):
        words = lines[i]
        if not words:
            i += 1
            continue
        key = words[0].upper()
        if key in ("ROOT", "JOINT"):
            # The importer joins names with spaces by '_'.
            joints.append({"name": "_".join(words[1:]), "rot": "", "offset": None, "has_pos": False,
                           "end": None, "parent": stack[-1] if stack else None})
            stack.append(len(joints) - 1)
        elif key == "END":
            stack.append(None)
        elif key == "OFFSET" and stack:
            offset = tuple(float(v) for v in words[1:4])
            if stack[-1] is None:
                joints[stack[-2]]["end"] = offset
            else:
                joints[stack[-1]]["offset"] = offset
        elif key == "CHANNELS" and stack and stack[-1] is not None:
            joint = joints[stack[-1]]
            for channel in words[2:]:
                channel = channel.lower()
                if channel.endswith("rotation"):
                    joint["rot"] += channel[0].upper()
                elif channel.endswith("position"):
                    joint["has_pos"] = True
        elif key == "}" and stack:
            stack.pop()
        elif key == "FRAMES:":
            frames = int(words[1])
        elif key == "MOTION" and stack:
            raise Failure(f"{path}: unbalanced braces before MOTION")
        i += 1
    if not joints:
        raise Failure(f"{path}: no ROOT in the HIERARCHY")
    if frames is None or frames < 1:
        raise Failure(f"{path}: no 'Frames: N' (N >= 1) in the MOTION section")
    return joints, frames


def import_bvh(path):
    # Debian's Blender 3.4.1 runs Python 3.11, and its BVH importer (io_anim_bvh/import_bvh.py, read_bvh)
    # opens the file with open(path, 'rU'); Python 3.11 removed the 'U' mode ("ValueError: invalid mode:
    # 'rU'"). Universal newlines are the default in text mode anyway, so for the importer's call only, 'U' is
    # dropped from the mode; builtins.open is restored right after.
    real_open = builtins.open

    def open_without_u(file, mode="r", *args, **kwargs):
        if isinstance(mode, str) and "U" in mode:
            mode = mode.replace("U", "") or "r"
        return real_open(file, mode, *args, **kwargs)

    builtins.open = open_without_u
    try:
        result = bpy.ops.import_anim.bvh(
            filepath=path, target="ARMATURE", global_scale=1.0, frame_start=FRAME_START, use_fps_scale=False,
            update_scene_fps=True, update_scene_duration=True, use_cyclic=False, rotate_mode="NATIVE",
            axis_forward="Y", axis_up="Z")
    finally:
        builtins.open = real_open
    if "FINISHED" not in result:
        raise Failure(f"Blender's BVH importer did not finish ({result}) for {path}")


def the_armature():
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise Failure(f"expected one armature in the scene, found {len(armatures)}")
    return armatures[0]


def action_keys(obj):
    """The sorted scene frames (possibly fractional) that carry keys in the object's action, over all curves."""
    if obj.animation_data is None or obj.animation_data.action is None:
        raise Failure(f"'{obj.name}' has no animation")
    frames = {}  # rounded -> the first exact time seen (curves may differ by float noise)
    for curve in obj.animation_data.action.fcurves:
        for key in curve.keyframe_points:
            frames.setdefault(round(key.co[0], 4), key.co[0])
    if not frames:
        raise Failure(f"'{obj.name}' has no keys")
    return [frames[k] for k in sorted(frames)]


def check_identity(matrix, what):
    if any(abs(matrix[r][c] - (1.0 if r == c else 0.0)) > 1e-9 for r in range(4) for c in range(4)):
        raise Failure(f"{what}: world matrix is not the identity, the axis mapping is not as documented:\n{matrix}")


def check_bvh_import(arm, joints, num_frames):
    check_identity(arm.matrix_world, "imported BVH armature")
    bones = arm.pose.bones
    for joint in joints:
        name = joint["name"]
        if name not in bones:
            raise Failure(f"the imported armature has no bone '{name}'")
        order = joint["rot"] or "XYZ"  # the importer's order for joints without rotation channels
        if len(order) == 3 and bones[name].rotation_mode != order:
            raise Failure(f"bone '{name}': rotation mode {bones[name].rotation_mode}, file channels say {order}")
        if joint["has_pos"] and any(abs(v) > 1e-12 for v in joint["offset"]):
            print(f"{PROG}: warning: joint '{name}' has position channels and a non-zero OFFSET; Blender places "
                  "it at the channels alone, kinmocap at OFFSET + channels", file=sys.stderr)
    if len(bones) != len(joints):
        raise Failure(f"the imported armature has {len(bones)} bones, the file {len(joints)} joints")
    keys = action_keys(arm)
    if keys != [float(FRAME_START + i) for i in range(num_frames)]:
        raise Failure(f"BVH of {num_frames} frames imported as {len(keys)} keys on frames {keys[0]:g}..{keys[-1]:g}; "
                      f"expected scene frames {FRAME_START}..{FRAME_START + num_frames - 1}")
    return keys


def end_site_position(arm, pose_bone, head_rest, end_offset):
    """World position of an End Site: the rest point moved by the bone's deformation."""
    rest = pose_bone.bone.matrix_local
    point = (head_rest[0] + end_offset[0], head_rest[1] + end_offset[1], head_rest[2] + end_offset[2])
    return arm.matrix_world @ pose_bone.matrix @ rest.inverted() @ Vector(point)


def write_positions(arm, joints, names, key_frames, out_path):
    """Row i of every joint is sampled at scene frame key_frames[i] (BVH frame i). names[i]: the bone of
    joints[i]. An End Site comes from that bone's deformation (BVH import) or from its own leaf bone (FBX
    import: joint['end_bone'])."""
    scene = bpy.context.scene
    bones = arm.pose.bones
    rows = ["frame,joint,x,y,z"]
    for frame, whole in enumerate(key_frames):
        scene.frame_set(int(math.floor(whole)), subframe=whole - math.floor(whole))
        for joint, name in zip(joints, names):
            pb = bones[name]
            head = arm.matrix_world @ pb.head
            rows.append(f"{frame},{joint['name']},{head.x:.9g},{head.y:.9g},{head.z:.9g}")
            if joint["end"] is None:
                continue
            if joint.get("end_bone"):
                p = arm.matrix_world @ bones[joint["end_bone"]].head
            else:
                p = end_site_position(arm, pb, pb.bone.head_local, joint["end"])
            rows.append(f"{frame},{joint['name']}/EndSite,{p.x:.9g},{p.y:.9g},{p.z:.9g}")
    with open(out_path, "w", encoding="utf-8") as f:
        f.write("\n".join(rows) + "\n")


def export_and_reimport_fbx(arm, joints, num_frames, fbx_path, fbx_csv):
    scene = bpy.context.scene
    # The importer only extends frame_end (to frame_start + N, one past the last key): bake exactly the keys.
    scene.frame_start, scene.frame_end = FRAME_START, FRAME_START + num_frames - 1
    fps, fps_base = scene.render.fps, scene.render.fps_base
    # Current frame at export: BVH frame 0. The round trip error grows with the distance from the pose that is
    # current at export (max 0.055 mm on 131_02.bvh with its last frame current, 0.036 mm with its first).
    scene.frame_set(FRAME_START)
    for obj in scene.objects:
        obj.select_set(obj == arm)
    result = bpy.ops.export_scene.fbx(
        filepath=fbx_path, use_selection=True, object_types={"ARMATURE"}, global_scale=1.0, apply_unit_scale=True,
        apply_scale_options="FBX_SCALE_NONE", axis_forward="Y", axis_up="Z", use_space_transform=True,
        bake_space_transform=False, add_leaf_bones=True, primary_bone_axis="Y", secondary_bone_axis="X",
        armature_nodetype="NULL", bake_anim=True, bake_anim_use_all_bones=True, bake_anim_use_nla_strips=False,
        bake_anim_use_all_actions=False, bake_anim_force_startend_keying=True, bake_anim_step=1.0,
        bake_anim_simplify_factor=0.0, use_metadata=True)
    if "FINISHED" not in result:
        raise Failure(f"Blender's FBX exporter did not finish ({result}) for {fbx_path}")

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.scene.render.fps, bpy.context.scene.render.fps_base = fps, fps_base
    result = bpy.ops.import_scene.fbx(
        filepath=fbx_path, use_manual_orientation=True, axis_forward="Y", axis_up="Z", global_scale=1.0,
        bake_space_transform=False, use_anim=True, anim_offset=0.0, ignore_leaf_bones=False,
        force_connect_children=False, automatic_bone_orientation=False, primary_bone_axis="Y",
        secondary_bone_axis="X", use_prepost_rot=True)
    if "FINISHED" not in result:
        raise Failure(f"Blender's FBX importer did not finish ({result}) for {fbx_path}")
    fbx_arm = the_armature()
    bones = fbx_arm.pose.bones
    names = []
    for joint in joints:
        if joint["name"] not in bones:
            raise Failure(f"the FBX armature has no bone '{joint['name']}'")
        names.append(joint["name"])
        # The exporter writes a leaf bone at the bone's tail. The BVH importer put the tail at the End Site,
        # except for End Sites no longer than 0.001 units, where it had to invent a tail: those are taken from
        # the bone's deformation, as on the BVH side.
        if joint["end"] is not None and math.hypot(*joint["end"]) > 0.001:
            leaf = joint["name"] + "_end"
            if leaf not in bones:
                raise Failure(f"the FBX armature has no leaf bone '{leaf}' for the End Site of '{joint['name']}'")
            joint["end_bone"] = leaf
    # BVH frame i is the i-th key: the exporter writes key times from fps / fps_base (120.00048 Hz for a
    # Frame Time of .0083333), the importer turns them into frames with the integer fps, so the keys drift
    # off whole frames by a few thousandths of a frame over a long take; sampling at the keys avoids
    # interpolating between them.
    keys = action_keys(fbx_arm)
    if len(keys) != num_frames or any(abs(b - a - 1) > 0.01 for a, b in zip(keys, keys[1:])):
        raise Failure(f"the FBX animation has {len(keys)} keys over frames {keys[0]:g}..{keys[-1]:g}; expected "
                      f"{num_frames} keys one frame apart")
    write_positions(fbx_arm, joints, names, keys, fbx_csv)
    return keys


def main():
    bvh_path, csv_path, fbx_path, fbx_csv = parse_args(sys.argv)
    if not os.path.isfile(bvh_path):
        raise Failure(f"{bvh_path}: no such file")
    joints, num_frames = read_bvh_header(bvh_path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    import_bvh(os.path.abspath(bvh_path))
    arm = the_armature()
    keys = check_bvh_import(arm, joints, num_frames)
    write_positions(arm, joints, [j["name"] for j in joints], keys, csv_path)
    print(f"{PROG}: {bvh_path}: {len(joints)} joints, {num_frames} frames (scene frames {FRAME_START}.."
          f"{FRAME_START + num_frames - 1}, scene frame_end {bpy.context.scene.frame_end}) -> {csv_path}")
    if fbx_path:
        keys = export_and_reimport_fbx(arm, joints, num_frames, os.path.abspath(fbx_path), fbx_csv)
        print(f"{PROG}: FBX round trip {fbx_path}: BVH frames 0..{num_frames - 1} = keys on scene frames "
              f"{keys[0]:.4g}..{keys[-1]:.6g} -> {fbx_csv}")


try:
    main()
except Failure as failure:
    print(f"{PROG}: error: {failure}", file=sys.stderr)
    sys.exit(1)
except Exception as exc:
    # An operator's failure is a RuntimeError holding the add-on's whole traceback: keep its last error line.
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    errors = [line for line in lines if re.match(r"^[A-Za-z_.]*(Error|Exception)\b", line)]
    message = errors[-1] if errors else " ".join(lines)
    print(f"{PROG}: error: {type(exc).__name__}: {message}", file=sys.stderr)
    sys.exit(1)
