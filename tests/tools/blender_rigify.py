"""Blender's own Rigify human, animated and exported by Blender; BVH files imported by Blender
(runs inside Blender).

``blender -b --factory-startup --python-exit-code 1 --python blender_rigify.py -- make OUT_DIR``
builds Rigify's human metarig (about 160 bones, root ``spine``, Z up, meters, about 2 m tall;
the armature object keeps the identity transform), skins a small mesh to it (a few boxes along
the body, automatic weights), keys 20 frames at 30 fps (scene frames 1..20): quaternion keys
on ``spine`` (with location keys too: root motion), ``spine.003``, ``thigh.L``, ``shin.L``,
``foot.L``, ``upper_arm.R``, ``forearm.R``, the neck and head, and location keys on the
unconnected non-root ``shoulder.L``. It writes

- ``OUT_DIR/rig_zup.bvh``: ``export_anim.bvh`` with default options (Blender's axes, Z up;
  file frame ``k`` is scene frame ``1 + k``),
- ``OUT_DIR/rig.glb``: ``export_scene.gltf`` (GLB, animation, skin; a key on scene frame ``f``
  is at ``f / 30`` seconds),
- ``OUT_DIR/pose.json``: ``{"bones": [names], "roots": [names], "fps": 30,
  "frame_range": [1, 20], "rest": {bone: [x, y, z]}, "heads": {frame: {bone: [x, y, z]}}}``,
  world heads in Blender's frame (``repr(float(frame))`` keys, like blender_gltf.py).

``... -- import-bvh IN.json OUT.json``: ``IN.json`` is a list of ``{"path": str}``; each BVH
file is imported with Blender's importer (default options: file +Y up becomes Blender +Z up,
file frame 0 on Blender frame 1) into an empty scene. ``OUT.json`` maps each path to
``{"bones": [names], "frame_range": [first, last], "heads": {frame: {bone: [x, y, z]}}}``
with the pose-bone world heads on every integer frame of the imported action's range (or
``{"error": traceback}``).
"""

from __future__ import annotations

import builtins
import json
import math
import sys
import traceback
from pathlib import Path
from typing import Any

import addon_utils  # type: ignore[import-not-found]
import bpy  # type: ignore[import-not-found]
import numpy
from mathutils import Quaternion, Vector  # type: ignore[import-not-found]

if not hasattr(numpy, "bool"):  # Blender 3.4's glTF add-on uses the alias numpy 1.24 removed
    numpy.bool = bool  # type: ignore[attr-defined]

FPS = 30
FIRST, LAST = 1, 20
ROTATED = {
    "spine": (Vector((0.0, 0.0, 1.0)), 40.0),
    "spine.003": (Vector((0.3, 1.0, 0.0)), 25.0),
    "thigh.L": (Vector((1.0, 0.2, 0.0)), -50.0),
    "shin.L": (Vector((1.0, 0.0, 0.0)), 60.0),
    "foot.L": (Vector((1.0, 0.0, 0.3)), 30.0),
    "upper_arm.R": (Vector((0.0, 1.0, 1.0)), 70.0),
    "forearm.R": (Vector((0.0, 0.0, 1.0)), -45.0),
    "spine.004": (Vector((1.0, 0.0, 0.0)), 20.0),  # neck
    "spine.006": (Vector((0.0, 1.0, 0.5)), -35.0),  # head
}
MOVED = {"spine": Vector((0.3, -0.6, 0.15)), "shoulder.L": Vector((0.05, 0.1, -0.08))}


def _open_without_u(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
    """``open`` with the ``U`` dropped from the mode (the BVH importer's ``"rU"``)."""
    return _OPEN(file, mode.replace("U", ""), *args, **kwargs)


_OPEN = builtins.open


def _clear() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _heads(arm: Any) -> dict[str, list[float]]:
    return {pb.name: list(arm.matrix_world @ pb.head) for pb in arm.pose.bones}


def _body(arm: Any) -> None:
    """A few low-poly boxes along the body, joined, skinned with automatic weights."""
    parts = []
    bones = arm.data.bones
    for name in ("spine", "spine.002", "spine.004", "spine.006", "thigh.L", "shin.L", "thigh.R",
                 "upper_arm.R", "forearm.R", "upper_arm.L"):  # fmt: skip
        bone = bones[name]
        head, tail = bone.head_local, bone.tail_local
        bpy.ops.mesh.primitive_cube_add(size=1.0, location=(head + tail) / 2)
        cube = bpy.context.active_object
        length = (tail - head).length
        cube.scale = (0.12, 0.12, max(length, 0.05))
        cube.rotation_mode = "QUATERNION"
        cube.rotation_quaternion = Vector((0.0, 0.0, 1.0)).rotation_difference(tail - head)
        parts.append(cube)
    bpy.ops.object.select_all(action="DESELECT")
    for part in parts:
        part.select_set(True)
    bpy.context.view_layer.objects.active = parts[0]
    bpy.ops.object.join()
    body = bpy.context.active_object
    body.name = "body"
    bpy.ops.object.transform_apply(location=True, rotation=True, scale=True)
    bpy.ops.object.select_all(action="DESELECT")
    body.select_set(True)
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.parent_set(type="ARMATURE_AUTO")
    if not any(len(v.groups) for v in body.data.vertices):  # heat weighting failed: by hand
        heads = {b.name: b.head_local for b in bones if b.use_deform}
        for v in body.data.vertices:
            name = min(heads, key=lambda n: (heads[n] - v.co).length)
            group = body.vertex_groups.get(name) or body.vertex_groups.new(name=name)
            group.add([v.index], 1.0, "REPLACE")


def _animate(arm: Any) -> None:
    bones = arm.data.bones
    for name in MOVED:
        if name != "spine":
            assert bones[name].parent is not None and not bones[name].use_connect, name
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="POSE")
    for frame, amount in ((FIRST, 0.0), (8, 1.0), (14, -0.6), (LAST, 0.4)):
        for name, (axis, degrees) in ROTATED.items():
            pb = arm.pose.bones[name]
            pb.rotation_mode = "QUATERNION"
            pb.rotation_quaternion = Quaternion(axis.normalized(), math.radians(degrees * amount))
            pb.keyframe_insert("rotation_quaternion", frame=frame)
        for name, move in MOVED.items():
            pb = arm.pose.bones[name]
            pb.location = move * amount
            pb.keyframe_insert("location", frame=frame)
    bpy.ops.object.mode_set(mode="OBJECT")
    arm.animation_data.action.name = "rigify_motion"


def make(out_dir: Path) -> None:
    _clear()
    out_dir.mkdir(parents=True, exist_ok=True)
    addon_utils.enable("rigify", default_set=True)
    addon_utils.enable("io_anim_bvh", default_set=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = FPS, 1.0
    scene.frame_start, scene.frame_end = FIRST, LAST
    bpy.ops.object.armature_human_metarig_add()
    arm = bpy.context.active_object
    arm.location = (0.0, 0.0, 0.0)
    assert arm.matrix_world == arm.matrix_world.Identity(4)
    _body(arm)
    _animate(arm)
    bpy.ops.object.select_all(action="DESELECT")
    arm.select_set(True)
    bpy.context.view_layer.objects.active = arm
    bpy.ops.export_anim.bvh(filepath=str(out_dir / "rig_zup.bvh"))
    bpy.ops.export_scene.gltf(
        filepath=str(out_dir / "rig.glb"), export_format="GLB", export_animations=True
    )
    bones = arm.data.bones
    pose: dict[str, Any] = {
        "bones": [b.name for b in bones],
        "roots": [b.name for b in bones if b.parent is None],
        "fps": FPS,
        "frame_range": [FIRST, LAST],
        "rest": {b.name: list(arm.matrix_world @ b.head_local) for b in bones},
        "heads": {},
    }
    for frame in range(FIRST, LAST + 1):
        scene.frame_set(frame)
        pose["heads"][repr(float(frame))] = _heads(arm)
    (out_dir / "pose.json").write_text(json.dumps(pose))


def _import_bvh(path: str) -> dict[str, Any]:
    _clear()
    addon_utils.enable("io_anim_bvh", default_set=True)
    scene = bpy.context.scene
    builtins.open = _open_without_u
    try:
        bpy.ops.import_anim.bvh(filepath=path)
    finally:
        builtins.open = _OPEN
    (arm,) = [o for o in scene.objects if o.type == "ARMATURE"]
    action = arm.animation_data.action
    first, last = (round(f) for f in action.frame_range)
    out: dict[str, Any] = {
        "bones": [b.name for b in arm.data.bones],
        "frame_range": [first, last],
        "heads": {},
    }
    for frame in range(first, last + 1):
        scene.frame_set(frame)
        out["heads"][repr(float(frame))] = _heads(arm)
    return out


def import_bvh(request: Path, result: Path) -> None:
    out: dict[str, Any] = {}
    for req in json.loads(request.read_text()):
        try:
            out[req["path"]] = _import_bvh(req["path"])
        except Exception:  # report per file, keep going
            out[req["path"]] = {"error": traceback.format_exc()}
    result.write_text(json.dumps(out))


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1 :]
    if argv[0] == "make":
        make(Path(argv[1]))
    elif argv[0] == "import-bvh":
        import_bvh(Path(argv[1]), Path(argv[2]))
    else:
        raise SystemExit(f"unknown subcommand {argv[0]!r}; expected make or import-bvh")


main()
