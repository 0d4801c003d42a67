"""glTF meshes (POSITION, NORMAL, JOINTS_n / WEIGHTS_n, indices, morph targets) and skins.

Attribute accessors of a primitive must agree on the vertex count, morph targets must match
it, every primitive of a mesh has the same number of targets, and joint indices stay inside
the skin of every node that draws the mesh; each failure names its pointer.
"""

from __future__ import annotations

import re

import numpy as np

from armatura.io.gltf.accessors import (
    FLOAT,
    FLOAT_OR_NORMALIZED_UNSIGNED,
    INDEX,
    UNSIGNED,
    Accessors,
    Kind,
)
from armatura.io.gltf.document import Ref
from armatura.io.gltf.nodes import Nodes
from armatura.scene.model import Mesh, MorphTarget, Primitive, Skin

__all__ = ["check_nodes", "read_meshes", "read_skins"]

_SKIN_SET = re.compile(r"(JOINTS|WEIGHTS)_\d+")


def _attribute(
    acc: Accessors, attrs: Ref, key: str, types: tuple[str, ...], kinds: Kind
) -> np.ndarray:
    index = attrs.index(key, len(acc), "accessors", required=True)
    assert index is not None
    return acc.read(index, attrs, key, types=types, kinds=kinds)


def _counts_agree(acc: Accessors, attrs: Ref, vertex_count: int, what: str) -> None:
    """Every attribute accessor of ``attrs`` holds ``vertex_count`` elements."""
    for key in attrs.value:
        index = attrs.index(key, len(acc), "accessors", required=True)
        assert index is not None
        count = acc.info(index).count
        if count != vertex_count:
            raise attrs.error(
                f"accessor {index} has count {count}, but {what} has {vertex_count} vertices",
                key,
            )


def _skin_sets(acc: Accessors, attrs: Ref) -> tuple[np.ndarray | None, np.ndarray | None]:
    """JOINTS_n and WEIGHTS_n side by side: ``(V, 4 * sets)`` each (None without any)."""
    names = [k for k in attrs.value if _SKIN_SET.fullmatch(k)]
    for k in names:
        if len(k.split("_")[1]) > 4:  # before int(): a set index of thousands of digits
            raise attrs.error(f"attribute {k[:20]}...: set index too large (at most 4 digits)")
    sets = sorted({int(k.split("_")[1]) for k in names})
    if sets != list(range(len(sets))):
        raise attrs.error(f"JOINTS_n / WEIGHTS_n sets {sets} are not numbered 0, 1, ...")
    for n in sets:
        for key, other in ((f"JOINTS_{n}", f"WEIGHTS_{n}"), (f"WEIGHTS_{n}", f"JOINTS_{n}")):
            if not attrs.has(key):
                raise attrs.error(f"{other} has no matching {key}", other)
    if not sets:
        return None, None
    joints = [_attribute(acc, attrs, f"JOINTS_{n}", ("VEC4",), UNSIGNED) for n in sets]
    weights = [
        _attribute(acc, attrs, f"WEIGHTS_{n}", ("VEC4",), FLOAT_OR_NORMALIZED_UNSIGNED)
        for n in sets
    ]
    for n, w in zip(sets, weights, strict=True):
        if np.any(w < 0.0):
            v = int(np.flatnonzero((w < 0.0).any(axis=1))[0])
            raise attrs.error(
                f"vertex {v} has the negative weight {float(w[v].min())!r} (weights must be >= 0)",
                f"WEIGHTS_{n}",
            )
    return np.concatenate(joints, axis=1), np.concatenate(weights, axis=1)


def _primitive(acc: Accessors, ref: Ref) -> Primitive:
    attrs = ref.obj("attributes", required=True)
    assert attrs is not None
    if not attrs.has("POSITION"):
        raise attrs.error("missing POSITION: armatura needs vertex positions")
    positions = _attribute(acc, attrs, "POSITION", ("VEC3",), FLOAT)
    v = positions.shape[0]
    _counts_agree(acc, attrs, v, "POSITION")
    normals = _attribute(acc, attrs, "NORMAL", ("VEC3",), FLOAT) if attrs.has("NORMAL") else None
    joints, weights = _skin_sets(acc, attrs)
    colors = (
        _attribute(acc, attrs, "COLOR_0", ("VEC3", "VEC4"), FLOAT_OR_NORMALIZED_UNSIGNED)
        if attrs.has("COLOR_0")
        else None
    )
    indices = None
    index = ref.index("indices", len(acc), "accessors")
    if index is not None:
        indices = acc.read(index, ref, "indices", types=("SCALAR",), kinds=INDEX)
        if indices.size and int(indices.max()) >= v:
            k = int(np.argmax(indices))
            raise ref.error(
                f"accessor {index} element {k} is vertex {int(indices[k])}, but POSITION has "
                f"{v} vertices",
                "indices",
            )
    mode = ref.integer("mode", default=4)
    if mode is not None and mode > 6:
        raise ref.error(f"mode {mode} is not a primitive mode (0..6)", "mode")
    targets = []
    for target in ref.objects("targets"):
        _counts_agree(acc, target, v, "the primitive's POSITION")
        t_pos = (
            _attribute(acc, target, "POSITION", ("VEC3",), FLOAT)
            if target.has("POSITION")
            else np.zeros((v, 3))
        )
        t_nrm = (
            _attribute(acc, target, "NORMAL", ("VEC3",), FLOAT) if target.has("NORMAL") else None
        )
        targets.append(MorphTarget(t_pos, t_nrm))
    return Primitive(
        positions=positions,
        indices=indices,
        normals=normals,
        joints=joints,
        weights=weights,
        targets=tuple(targets),
        mode=4 if mode is None else mode,
        colors=None if colors is None else np.clip(colors, 0.0, 1.0),
    )


def read_meshes(doc: Ref, acc: Accessors) -> list[Mesh]:
    """Every mesh, its primitives and default morph weights."""
    meshes = []
    for ref in doc.objects("meshes"):
        prims = ref.objects("primitives", required=True, min_items=1)
        primitives = [_primitive(acc, p) for p in prims]
        m = len(primitives[0].targets)
        for p, prim in zip(prims, primitives, strict=True):
            if len(prim.targets) != m:
                raise p.error(
                    f"{len(prim.targets)} morph targets, but primitive 0 has {m} "
                    "(all primitives of a mesh have the same targets)",
                    "targets",
                )
        weights = ref.numbers("weights")
        if weights is not None and len(weights) != m:
            raise ref.error(f"{len(weights)} weights for {m} morph targets", "weights")
        names: tuple[str, ...] = ()
        extras = ref.value.get("extras")
        if isinstance(extras, dict):
            target_names = extras.get("targetNames")
            if (
                isinstance(target_names, list)
                and len(target_names) == m
                and all(isinstance(n, str) for n in target_names)
            ):
                names = tuple(target_names)
        meshes.append(
            Mesh(
                name=ref.string("name") or "",
                primitives=tuple(primitives),
                weights=np.asarray(weights if weights is not None else np.zeros(m), dtype=float),
                target_names=names,
            )
        )
    return meshes


def read_skins(doc: Ref, acc: Accessors, node_count: int) -> list[Skin]:
    """Every skin: joints (node indices), inverse bind matrices (identity when absent)."""
    skins = []
    for ref in doc.objects("skins"):
        joints = ref.indices("joints", node_count, "nodes", required=True)
        if not joints:
            raise ref.error("a skin needs at least one joint", "joints")
        index = ref.index("inverseBindMatrices", len(acc), "accessors")
        if index is None:
            inverse_bind = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
        else:
            ibm = acc.read(index, ref, "inverseBindMatrices", types=("MAT4",), kinds=FLOAT)
            if ibm.shape[0] < len(joints):
                raise ref.error(
                    f"accessor {index} holds {ibm.shape[0]} matrices for {len(joints)} joints",
                    "inverseBindMatrices",
                )
            inverse_bind = ibm[: len(joints)]
            off = np.abs(inverse_bind[:, 3] - [0.0, 0.0, 0.0, 1.0]).max(axis=1)
            if np.any(off > 1e-6):
                k = int(np.flatnonzero(off > 1e-6)[0])
                raise ref.error(
                    f"matrix {k} of accessor {index} is not affine (last row "
                    f"{inverse_bind[k, 3].tolist()})",
                    "inverseBindMatrices",
                )
        skins.append(
            Skin(
                name=ref.string("name") or "",
                joints=np.asarray(joints, dtype=np.int32),
                inverse_bind=inverse_bind,
                skeleton=ref.index("skeleton", node_count, "nodes"),
            )
        )
    return skins


def check_nodes(doc: Ref, nodes: Nodes, meshes: list[Mesh], skins: list[Skin]) -> None:
    """Node-level consistency: a skin needs a mesh whose joint indices fit it; node weights
    need a mesh with that many morph targets."""
    mesh_refs = doc.objects("meshes")
    tops: dict[tuple[int, int], int] = {}  # (mesh, primitive) -> its largest joint index
    for i, ref in enumerate(nodes.refs):
        m, s, w = nodes.mesh[i], nodes.skin[i], nodes.weights[i]
        if s is not None and m is None:
            raise ref.error("node has a skin but no mesh", "skin")
        if w is not None:
            if m is None:
                raise ref.error("node has weights but no mesh", "weights")
            if len(w) != meshes[m].target_count:
                raise ref.error(
                    f"{len(w)} weights, but mesh {m} has {meshes[m].target_count} morph targets",
                    "weights",
                )
        if s is None or m is None:
            continue
        joint_count = skins[s].joints.size
        for p, prim in enumerate(meshes[m].primitives):
            if prim.joints is None or not prim.joints.size:
                continue
            top = tops.get((m, p), -1)
            if top < 0:  # once per primitive, not per node using it
                top = tops[m, p] = int(prim.joints.max())
            if top >= joint_count:
                column = int(np.flatnonzero((prim.joints >= joint_count).any(axis=0))[0])
                attrs = mesh_refs[m].objects("primitives")[p].member("attributes")
                raise attrs.error(
                    f"joint index {top} is out of range for skin {s} of node {i} "
                    f"({joint_count} joints)",
                    f"JOINTS_{column // 4}",
                )
