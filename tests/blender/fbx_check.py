"""Blender as the reader of kinmocap's FBX export: writes the bones' world positions per frame.

  blender -b --factory-startup --python-exit-code 1 --python tests/blender/fbx_check.py -- IN.fbx OUT.csv

Imports IN.fbx with Blender's FBX importer (bpy.ops.import_scene.fbx, the axes kinmocap exports with: Y up,
-Z forward), and writes "frame,joint,x,y,z" for every key frame (0-based) and bone head in Blender's world
(metres, Z up; the FBX's Y up becomes Blender's Z). Prints "fbx_check: BONES bones, FRAMES frames".
Any error: one line "fbx_check: error: ..." and exit status 1.
"""

import sys

import bpy


def main():
    args = sys.argv[sys.argv.index("--") + 1:]
    if len(args) != 2:
        raise RuntimeError("fbx_check: error: usage: fbx_check.py -- IN.fbx OUT.csv")
    source, target = args
    bpy.ops.wm.read_factory_settings(use_empty=True)
    result = bpy.ops.import_scene.fbx(filepath=source, axis_forward="-Z", axis_up="Y", use_anim=True,
                                      automatic_bone_orientation=False, ignore_leaf_bones=False)
    if "FINISHED" not in result:
        raise RuntimeError(f"fbx_check: error: Blender's FBX importer failed on {source}")
    armatures = [o for o in bpy.context.scene.objects if o.type == "ARMATURE"]
    if len(armatures) != 1:
        raise RuntimeError(f"fbx_check: error: expected one armature, found {len(armatures)}")
    arm = armatures[0]
    if arm.animation_data is None or arm.animation_data.action is None:
        raise RuntimeError("fbx_check: error: the armature has no animation")
    keys = sorted({round(k.co[0]) for c in arm.animation_data.action.fcurves for k in c.keyframe_points})
    scene = bpy.context.scene
    with open(target, "w", encoding="utf-8") as out:
        out.write("frame,joint,x,y,z\n")
        for index, frame in enumerate(keys):
            scene.frame_set(frame)
            for bone in arm.pose.bones:
                p = arm.matrix_world @ bone.head
                out.write(f"{index},{bone.name},{p.x:.9g},{p.y:.9g},{p.z:.9g}\n")
    print(f"fbx_check: {len(arm.pose.bones)} bones, {len(keys)} frames")


main()
