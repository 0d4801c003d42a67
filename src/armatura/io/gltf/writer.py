"""glTF 2.0 writer: an :class:`~armatura.scene.model.Asset` to ``.glb`` or ``.gltf``.

``write(path, asset)`` picks the container from the suffix: ``.glb`` is one JSON chunk (padded
with spaces) and one BIN chunk (4-byte aligned); ``.gltf`` is JSON with the buffer embedded as a
``data:`` URI, or beside it as ``<stem>.bin`` with ``external_buffer=True``. What goes in:

- **Nodes** in the asset's glTF order, named by the skeleton's (unique) joint names, with their
  rest TRS (defaults left out, rotations normalized). A node with a skin is moved to the scene
  root, as glTF recommends (its transform and parents do not affect a skinned mesh); one that
  has children or a transform (static or animated) keeps them and hands its mesh, skin and
  morph weights to a new root node ``<name>.skinned``.
- **Meshes**: float32 POSITION (with min / max), unit NORMAL, JOINTS_n as UNSIGNED_BYTE or
  UNSIGNED_SHORT, float32 WEIGHTS_n whose rows sum to 1 after float32 rounding, indices as
  UNSIGNED_SHORT or UNSIGNED_INT, morph targets (POSITION with min / max, NORMAL; sparse
  accessors when that is smaller, as for targets that move few vertices), default
  ``weights`` and ``extras.targetNames``; COLOR_0 (float32), with one plain non-metallic material
  (:data:`VERTEX_COLOR_MATERIAL`) for the primitives that have it.
- **Skins**: joints, float32 inverse bind matrices and ``skeleton`` (the joints' closest common
  root when the asset gives none).
- **Animations**, one per clip: STEP, LINEAR and CUBICSPLINE tracks as they are (times float32,
  rotation keys normalized in float32); bezier, rotation_spline and eased linear tracks baked to
  LINEAR at ``bake_rate`` keys per second (:mod:`armatura.io.gltf.bake`).
- ``asset.generator`` is ``"armatura <version>"``.

Everything the writer changed or could not keep (baked tracks, moved nodes, renormalized skin
weights, empty clips skipped) is a note: passed to ``report`` when given, an
:class:`~armatura.errors.ArmaturaWarning` otherwise. Files are written atomically
(:mod:`armatura.io.files`). Every file written this way passes the Khronos glTF validator with
no errors and no warnings (tests/io/test_gltf_write.py). Conventions: docs/conventions.md.
"""

from __future__ import annotations

import base64
import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from armatura import __version__
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.io.files import write_bytes
from armatura.io.gltf.bake import bake_clip, check_rate
from armatura.io.gltf.mesh_json import mesh_json, skin_json
from armatura.io.gltf.packing import Buffers, float32, glb, normalized_quats
from armatura.scene.model import Asset

__all__ = ["Encoded", "encode", "write"]

Encoded = tuple[dict[str, Any], bytes, tuple[str, ...]]
_MODES = {"step": "STEP", "linear": "LINEAR", "cubicspline": "CUBICSPLINE"}


def write(
    path: str | os.PathLike[str],
    asset: Asset,
    *,
    bake_rate: float = 30.0,
    external_buffer: bool = False,
    report: Callable[[str], None] | None = None,
) -> Path:
    """Write ``asset`` to ``path`` (``.glb`` or ``.gltf``, see the module docstring)."""
    target = Path(path)
    suffix = target.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise ValidationError(f"path: expected a .glb or .gltf file name, got {target.name!r}")
    if external_buffer and suffix == ".glb":
        raise ValidationError("external_buffer: only .gltf files have external buffers")
    document, binary, notes = encode(asset, bake_rate=bake_rate)
    for note in notes:
        if report is not None:
            report(note)
        else:
            warnings.warn(f"{target.name}: {note}", ArmaturaWarning, stacklevel=2)
    if suffix == ".glb":
        return write_bytes(target, glb(document, binary))
    if binary:
        buffer = document["buffers"][0]
        if external_buffer:
            name = f"{target.stem}.bin"
            write_bytes(target.with_name(name), binary)
            buffer["uri"] = quote(name)
        else:
            buffer["uri"] = "data:application/octet-stream;base64," + base64.b64encode(
                binary
            ).decode("ascii")
    text = json.dumps(document, indent=1, allow_nan=False) + "\n"
    return write_bytes(target, text.encode("utf-8"))


#: The one material written: primitives with COLOR_0 use it so viewers show their colours on a
#: plain dielectric surface (glTF's default material is fully metallic, which renders near black
#: without an environment map).
VERTEX_COLOR_MATERIAL: dict[str, Any] = {
    "name": "vertex colors",
    "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.7},
}


def encode(asset: Asset, *, bake_rate: float = 30.0) -> Encoded:
    """``(document, binary, notes)``: the glTF JSON (``buffers[0]`` without a ``uri``), the
    buffer's bytes and the notes (see the module docstring)."""
    if not isinstance(asset, Asset):
        raise ValidationError(f"asset: expected an Asset, got {type(asset).__name__}")
    rate = check_rate(bake_rate)
    buffers = Buffers()
    notes: list[str] = []
    nodes, scenes, mesh_node = _nodes(asset, notes)
    document: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": f"armatura {__version__}"},
    }
    if scenes:
        document["scene"] = asset.scene if asset.scene is not None and asset.scenes else 0
        document["scenes"] = scenes
    document["nodes"] = nodes
    if asset.meshes:
        document["meshes"] = [mesh_json(asset, m, buffers, notes) for m in range(len(asset.meshes))]
        if any("material" in p for m in document["meshes"] for p in m["primitives"]):
            document["materials"] = [VERTEX_COLOR_MATERIAL]
    if asset.skins:
        document["skins"] = [skin_json(asset, k, buffers) for k in range(len(asset.skins))]
    animations = _animations(asset, mesh_node, rate, buffers, notes)
    if animations:
        document["animations"] = animations
    if buffers.accessors:
        document["accessors"] = buffers.accessors
        document["bufferViews"] = buffers.views
        document["buffers"] = [{"byteLength": len(buffers.binary)}]
    return document, buffers.binary, tuple(notes)


def _trs(asset: Asset, joint: int) -> dict[str, Any]:
    rest = asset.skeleton.rest
    out: dict[str, Any] = {}
    t, r, s = rest.translation[joint], rest.rotation[joint], rest.scale[joint]
    if np.any(t != 0.0):
        out["translation"] = [float(v) for v in t]
    r = r / np.linalg.norm(r)
    if np.any(r != np.array([0.0, 0.0, 0.0, 1.0])):
        out["rotation"] = [float(v) for v in r]
    if np.any(s != 1.0):
        out["scale"] = [float(v) for v in s]
    return out


def _nodes(
    asset: Asset, notes: list[str]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[int, int]]:
    """glTF nodes, scenes, and the node carrying each moved skinned mesh."""
    names = asset.skeleton.names
    joint_of_node = asset.joint_of_node
    count = asset.node_count
    parent = [asset.node_parent(i) for i in range(count)]
    children: list[list[int]] = [[] for _ in range(count)]
    for j in range(count):
        p = int(asset.skeleton.parents[j])
        if p >= 0:
            children[int(asset.node_of_joint[p])].append(int(asset.node_of_joint[j]))
    nodes: list[dict[str, Any]] = []
    for i in range(count):
        node: dict[str, Any] = {"name": names[joint_of_node[i]], **_trs(asset, joint_of_node[i])}
        if asset.node_mesh[i] is not None:
            node["mesh"] = int(asset.node_mesh[i])  # type: ignore[arg-type]
        if asset.node_skin[i] is not None:
            node["skin"] = int(asset.node_skin[i])  # type: ignore[arg-type]
        weights = asset.node_weights[i]
        if weights is not None:
            node["weights"] = [float(v) for v in weights]
        nodes.append(node)

    def root(i: int) -> int:
        while parent[i] >= 0:
            i = parent[i]
        return i

    scene_roots = [list(s) for s in asset.scenes] or [[i for i in range(count) if parent[i] < 0]]
    taken = set(names)
    node_of = {n: int(asset.node_of_joint[j]) for j, n in enumerate(names)}
    animated = {
        node_of.get(c.target) for clip in asset.clips for c in clip.channels if c.path != "weights"
    }
    mesh_node: dict[int, int] = {}
    for i in range(count):
        if asset.node_skin[i] is None:
            continue
        moves = any(k in nodes[i] for k in ("translation", "rotation", "scale")) or i in animated
        if not (children[i] or moves or parent[i] >= 0):
            continue  # a root without a transform: as glTF recommends
        top = root(i)
        moved = i
        if children[i] or moves:
            moved = len(nodes)
            name = _unique(f"{names[joint_of_node[i]]}.skinned", taken)
            keys = [k for k in ("mesh", "skin", "weights") if k in nodes[i]]
            carried: dict[str, Any] = {k: nodes[i].pop(k) for k in keys}
            nodes.append({"name": name, **carried})
            mesh_node[i] = moved
            what = f"its skinned mesh moved to a new root node {name!r}"
        else:
            children[parent[i]].remove(i)
            what = "moved to the scene root"
        for roots in scene_roots:
            if top in roots and moved not in roots:
                roots.append(moved)
        notes.append(
            f"node {names[joint_of_node[i]]!r}: {what} (glTF ignores the transforms of and "
            "above a skinned mesh)"
        )
    for i, kids in enumerate(children):
        if kids:
            nodes[i]["children"] = kids
    scenes: list[dict[str, Any]] = [{"nodes": roots} if roots else {} for roots in scene_roots]
    if not asset.scenes and scenes and asset.name:
        scenes[0]["name"] = asset.name
    return nodes, scenes, mesh_node


def _unique(name: str, taken: set[str]) -> str:
    out, k = name, 1
    while out in taken:
        out, k = f"{name}.{k}", k + 1
    taken.add(out)
    return out


def _output(path: str, values: np.ndarray, mode: str, where: str) -> np.ndarray:
    """Sampler output values, float32, one row per output element."""
    if path == "rotation":
        if mode == "CUBICSPLINE":
            out = float32(values, where).copy()
            out[:, 1] = normalized_quats(values[:, 1], where)
            return out.reshape(-1, 4)
        return normalized_quats(values, where)
    out = float32(values, where)
    return out.reshape(-1) if path == "weights" else out.reshape(-1, 3)


def _animations(
    asset: Asset, mesh_node: dict[int, int], rate: float, buffers: Buffers, notes: list[str]
) -> list[dict[str, Any]]:
    node_of = {n: int(asset.node_of_joint[j]) for j, n in enumerate(asset.skeleton.names)}
    animations = []
    for clip in asset.clips:
        clip, baked = bake_clip(clip, rate=rate)
        notes.extend(baked)
        if not clip.channels:
            notes.append(f"clip {clip.name!r}: no channels, not written")
            continue
        samplers: list[dict[str, Any]] = []
        channels: list[dict[str, Any]] = []
        for c in clip.channels:
            where = f"clip {clip.name!r} channel {c.target}.{c.path}"
            if c.target not in node_of:
                raise ValidationError(f"{where}: the target is not a node of the asset")
            node = node_of[c.target]
            track = c.track
            mode, values = _MODES[track.interpolation], track.values
            if mode == "CUBICSPLINE" and track.key_count == 1:
                mode, values = "STEP", track.key_values
            if c.path == "weights":
                _check_weights(asset, node, track.element_shape, where)
                node = mesh_node.get(node, node)
            times = float32(track.times, f"{where} times")
            if times[0] < 0 or np.any(np.diff(times) <= 0):
                raise ValidationError(
                    f"{where}: key times must be >= 0 and stay increasing in float32"
                )
            samplers.append(
                {
                    "input": buffers.add(times, use="INPUT", bounds=True),
                    "interpolation": mode,
                    "output": buffers.add(_output(c.path, values, mode, where), use="OUTPUT"),
                }
            )
            target = {"node": node, "path": c.path}
            channels.append({"sampler": len(samplers) - 1, "target": target})
        animations.append({"name": clip.name, "channels": channels, "samplers": samplers})
    return animations


def _check_weights(asset: Asset, node: int, shape: tuple[int, ...], where: str) -> None:
    mesh = asset.node_mesh[node]
    count = asset.meshes[mesh].target_count if mesh is not None else 0
    if count == 0 or shape != (count,):
        raise ValidationError(
            f"{where}: expected {count} weights per key (the node's morph targets), got {shape}"
        )
