"""Import glTF files into Blender and report what came in (runs inside Blender).

``blender -b --factory-startup --python-exit-code 1 --python blender_gltf.py -- IN.json OUT.json``

``IN.json`` is a list of ``{"path": str, "fps": int, "frames": [float, ...], "vertices": bool,
"shape_key_values": bool}`` (fractional frames are evaluated as subframes; ``vertices`` and
``shape_key_values`` are optional). For each file,
Blender starts from an empty scene at ``fps`` frames per second (its glTF importer puts a key
at time ``t`` on frame ``t * fps``) and imports it; ``OUT.json`` maps each path to
``{"bones": {armature: [bone names]}, "actions": [{"name", "frame_range"}],
"shape_keys": {mesh object: number of shape keys without the basis},
"heads": {frame: {bone: [x, y, z]}}}`` with the pose-bone heads in world space (Blender's
Z-up frame: Blender ``(x, y, z)`` is glTF ``(x, -z, y)``) after ``scene.frame_set``, keyed by
``repr(float(frame))``; with ``vertices``, also ``"vertices": {frame: {mesh object: [[x, y, z],
...]}}``, the evaluated (skinned, morphed) mesh in world space.
"""

from __future__ import annotations

import json
import math
import sys
import traceback
from typing import Any

import bpy  # type: ignore[import-not-found]


def _clear() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)


def _vertices(objects: list[Any]) -> dict[str, list[list[float]]]:
    depsgraph = bpy.context.evaluated_depsgraph_get()
    out = {}
    for obj in objects:
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        out[obj.name] = [list(evaluated.matrix_world @ v.co) for v in mesh.vertices]
        evaluated.to_mesh_clear()
    return out


def _key_values(objects: list[Any]) -> dict[str, dict[str, float]]:
    return {
        o.name: {k.name: float(k.value) for k in o.data.shape_keys.key_blocks[1:]}
        for o in objects
        if o.data.shape_keys is not None
    }


def _report(
    path: str, fps: int, frames: list[float], vertices: bool, keys: bool = False
) -> dict[str, Any]:
    _clear()
    scene = bpy.context.scene
    scene.render.fps = fps
    scene.render.fps_base = 1.0
    bpy.ops.import_scene.gltf(filepath=path)
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    out: dict[str, Any] = {
        "bones": {a.name: [b.name for b in a.data.bones] for a in armatures},
        "actions": [
            {"name": a.name, "frame_range": [float(a.frame_range[0]), float(a.frame_range[1])]}
            for a in bpy.data.actions
        ],
        "shape_keys": {
            o.name: len(o.data.shape_keys.key_blocks) - 1
            for o in scene.objects
            if o.type == "MESH" and o.data.shape_keys is not None
        },
        "heads": {},
        "vertices": {},
        "shape_key_values": {},
    }
    meshes = [o for o in scene.objects if o.type == "MESH"]
    for frame in frames:
        whole = math.floor(frame)
        scene.frame_set(whole, subframe=frame - whole)
        heads: dict[str, list[float]] = {}
        for arm in armatures:
            for pbone in arm.pose.bones:
                heads[pbone.name] = list(arm.matrix_world @ pbone.head)
        out["heads"][repr(float(frame))] = heads
        if vertices:
            out["vertices"][repr(float(frame))] = _vertices(meshes)
        if keys:
            out["shape_key_values"][repr(float(frame))] = _key_values(meshes)
    return out


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1 :]
    with open(argv[0]) as f:
        requests = json.load(f)
    result: dict[str, Any] = {}
    for req in requests:
        try:
            frames = [float(f) for f in req["frames"]]
            vertices = bool(req.get("vertices", False))
            keys = bool(req.get("shape_key_values", False))
            result[req["path"]] = _report(req["path"], int(req["fps"]), frames, vertices, keys)
        except Exception:  # report per file, keep going
            result[req["path"]] = {"error": traceback.format_exc()}
    with open(argv[1], "w") as f:
        json.dump(result, f)


main()
