"""Blender's own BVH export and import, run in a child process by test_foreign_files.py (bpy must not
share a process with pxr or Warp): ``python blender_bvh.py export OUT.bvh OUT.npz`` builds and animates an
armature and exports it with Blender's default options; ``python blender_bvh.py import IN.bvh OUT.npz``
imports a BVH with Blender's default options (y up, -z forward). Both save every bone's head in world
coordinates per frame, as Blender computes them, shape (frames, bones, 3) [m], with the bone names."""

import sys

import bpy
import numpy as np

FRAMES = 12


def heads(obj, frames) -> np.ndarray:
    scene = bpy.context.scene
    out = []
    for frame in frames:
        scene.frame_set(frame)
        out.append([list(obj.matrix_world @ bone.head) for bone in obj.pose.bones])
    return np.array(out)


def build_and_export(path: str):
    """A hips -> arm -> forearm -> stick chain: arm and forearm unconnected (position channels), the stick
    connected (rotations only); rotation modes XYZ, ZXY, quaternion; random poses and locations."""
    rng = np.random.default_rng(7)
    armature = bpy.data.armatures.new("player")
    obj = bpy.data.objects.new("player", armature)
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    bpy.ops.object.mode_set(mode="EDIT")
    layout = [("hips", None, (0, 0, 1.0), (0, 0, 1.15), False), ("arm", "hips", (0.05, -0.2, 1.4), (0.33, -0.2, 1.4), False),
              ("forearm", "arm", (0.35, -0.2, 1.38), (0.6, -0.15, 1.3), False),
              ("stick", "forearm", (0.6, -0.15, 1.3), (0.9, -0.05, 1.1), True)]
    for name, parent, head, tail, connect in layout:
        bone = armature.edit_bones.new(name)
        bone.head, bone.tail = head, tail
        if parent:
            bone.parent = armature.edit_bones[parent]
            bone.use_connect = connect
    bpy.ops.object.mode_set(mode="POSE")
    modes = {"hips": "XYZ", "arm": "ZXY", "forearm": "QUATERNION", "stick": "YZX"}
    for frame in range(1, FRAMES + 1):
        for bone in obj.pose.bones:
            bone.rotation_mode = modes[bone.name]
            if bone.rotation_mode == "QUATERNION":
                q = rng.normal(size=4)
                bone.rotation_quaternion = q / np.linalg.norm(q)
                bone.keyframe_insert("rotation_quaternion", frame=frame)
            else:
                bone.rotation_euler = rng.uniform(-0.8, 0.8, 3)
                bone.keyframe_insert("rotation_euler", frame=frame)
            if not bone.bone.use_connect:
                bone.location = rng.uniform(-0.1, 0.1, 3)
                bone.keyframe_insert("location", frame=frame)
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.context.scene.render.fps = 24
    bpy.ops.export_anim.bvh(filepath=path, frame_start=1, frame_end=FRAMES)
    return obj


def main():
    import addon_utils  # one of Blender's modules, importable once bpy is

    addon_utils.enable("io_anim_bvh", default_set=True)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    addon_utils.enable("io_anim_bvh", default_set=True)
    action, bvh, out = sys.argv[1:4]
    if action == "export":
        obj = build_and_export(bvh)
        frames = range(1, FRAMES + 1)
    else:
        bpy.ops.import_anim.bvh(filepath=bvh, global_scale=1.0, use_fps_scale=False, update_scene_duration=True)
        obj = bpy.context.object
        first, last = obj.animation_data.action.frame_range
        frames = range(int(first), int(last) + 1)
    np.savez(out, names=np.array([bone.name for bone in obj.pose.bones]), heads=heads(obj, frames))


if __name__ == "__main__":
    main()
