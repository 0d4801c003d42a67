"""Meshes and skins for the glTF writer (internal to :mod:`armatura.io.gltf.writer`)."""

from __future__ import annotations

from typing import Any

import numpy as np

from armatura.errors import ValidationError
from armatura.io.gltf.packing import (
    ARRAY_BUFFER,
    ELEMENT_ARRAY_BUFFER,
    Buffers,
    float32,
    normalized_weights,
    unit_vectors,
)
from armatura.scene.model import Asset, Primitive

__all__ = ["common_root", "mesh_json", "skin_json"]


def _attributes(p: Primitive, where: str, buffers: Buffers, notes: list[str]) -> dict[str, int]:
    attributes = {
        "POSITION": buffers.add(
            float32(p.positions, f"{where}.positions"),
            use="POSITION",
            target=ARRAY_BUFFER,
            bounds=True,
        )
    }
    if p.normals is not None:
        normals, zero = unit_vectors(p.normals)
        if zero:
            notes.append(f"{where}: {zero} zero-length normal(s) written as +Y")
        attributes["NORMAL"] = buffers.add(normals, use="NORMAL", target=ARRAY_BUFFER)
    if p.colors is not None:
        attributes["COLOR_0"] = buffers.add(
            float32(p.colors, f"{where}.colors"), use="COLOR", target=ARRAY_BUFFER
        )
    if p.joints is not None and p.weights is not None:
        joints, weights, empty, off = normalized_weights(p.joints, p.weights)
        if empty:
            notes.append(f"{where}: {empty} vertex(es) without skin weights bound to one joint")
        if off:
            notes.append(f"{where}: skin weights of {off} vertex(es) renormalized to sum to 1")
        top = int(joints.max(initial=0))
        if top > 65535:
            raise ValidationError(f"{where}.joints: joint index {top} exceeds UNSIGNED_SHORT")
        dtype = np.uint8 if top < 256 else np.uint16
        for n in range(joints.shape[1] // 4):
            cols = slice(4 * n, 4 * n + 4)
            attributes[f"JOINTS_{n}"] = buffers.add(
                joints[:, cols].astype(dtype), use="JOINTS", target=ARRAY_BUFFER
            )
            attributes[f"WEIGHTS_{n}"] = buffers.add(
                np.ascontiguousarray(weights[:, cols]), use="WEIGHTS", target=ARRAY_BUFFER
            )
    return attributes


def mesh_json(asset: Asset, m: int, buffers: Buffers, notes: list[str]) -> dict[str, Any]:
    mesh = asset.meshes[m]
    primitives = []
    for k, p in enumerate(mesh.primitives):
        where = f"mesh {mesh.name!r} primitive {k}"
        out: dict[str, Any] = {"attributes": _attributes(p, where, buffers, notes)}
        if p.indices is not None:
            top = int(p.indices.max(initial=0))
            dtype = np.uint16 if top < 65535 else np.uint32
            out["indices"] = buffers.add(
                p.indices.astype(dtype), use="INDICES", target=ELEMENT_ARRAY_BUFFER
            )
        if p.targets:
            targets = []
            for t, target in enumerate(p.targets):
                entry = {
                    "POSITION": buffers.add_sparse(
                        float32(target.positions, f"{where} target {t}"),
                        use="TARGET_POSITION",
                        bounds=True,
                    )
                }
                if target.normals is not None:
                    entry["NORMAL"] = buffers.add_sparse(
                        float32(target.normals, f"{where} target {t}"), use="TARGET_NORMAL"
                    )
                targets.append(entry)
            out["targets"] = targets
        if p.mode != 4:
            out["mode"] = int(p.mode)
        if p.colors is not None:
            out["material"] = 0  # gltf.VERTEX_COLOR_MATERIAL
        primitives.append(out)
    result: dict[str, Any] = {"name": mesh.name, "primitives": primitives}
    if mesh.target_count:
        result["weights"] = [float(v) for v in mesh.weights]
        if len(mesh.target_names) == mesh.target_count:
            result["extras"] = {"targetNames": list(mesh.target_names)}
    return result


def common_root(asset: Asset, joints: np.ndarray) -> int | None:
    """Closest common ancestor-or-self node of ``joints`` (None across several trees)."""

    def path(i: int) -> list[int]:
        out = [i]
        while (i := asset.node_parent(i)) >= 0:
            out.append(i)
        return out[::-1]

    paths = [path(int(i)) for i in joints]
    common: int | None = None
    for level in zip(*paths, strict=False):
        if len(set(level)) != 1:
            break
        common = level[0]
    return common


def skin_json(asset: Asset, k: int, buffers: Buffers) -> dict[str, Any]:
    skin = asset.skins[k]
    ibm = float32(skin.inverse_bind, f"skin {skin.name!r} inverse_bind").copy()
    ibm[:, 3] = np.array([0.0, 0.0, 0.0, 1.0], dtype=np.float32)
    out: dict[str, Any] = {
        "name": skin.name,
        "inverseBindMatrices": buffers.add(ibm, use="IBM"),
        "joints": [int(j) for j in skin.joints],
    }
    skeleton = skin.skeleton if skin.skeleton is not None else common_root(asset, skin.joints)
    if skeleton is not None:
        out["skeleton"] = int(skeleton)
    return out
