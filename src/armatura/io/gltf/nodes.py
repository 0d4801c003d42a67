"""The glTF node hierarchy: parents from ``children``, local TRS, scenes and joint names.

A node appears in at most one ``children`` array and the hierarchy has no cycles (a
:class:`~armatura.errors.ParseError` at the offending ``/nodes/i/children/k`` otherwise).
``matrix`` nodes are decomposed to TRS (a matrix with shear warns: TRS cannot hold it).
Rotations are normalized (warning when they were not unit to 1e-3).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from armatura._checks import Float
from armatura.errors import ArmaturaWarning, ParseError
from armatura.io.gltf.document import Ref
from armatura.math import quat, transform

__all__ = ["Nodes", "read_nodes", "read_scenes", "unique_names"]

#: a rotation farther than this from unit length warns when normalized
UNIT_TOLERANCE = 1e-3
#: relative error of a TRS rebuilt from a matrix beyond which the matrix has shear
SHEAR_TOLERANCE = 1e-5


@dataclass(frozen=True, slots=True)
class Nodes:
    """Per glTF node (in file order): parent, local TRS and the node's references."""

    refs: list[Ref]
    parents: list[int]
    translation: Float
    rotation: Float
    scale: Float
    names: list[str | None]
    mesh: list[int | None]
    skin: list[int | None]
    weights: list[list[float] | None]
    matrix: list[bool]


def _trs(ref: Ref, i: int) -> tuple[Float, Float, Float, bool]:
    matrix = ref.numbers("matrix", 16)
    t = ref.numbers("translation", 3)
    r = ref.numbers("rotation", 4)
    s = ref.numbers("scale", 3)
    if matrix is not None:
        if t is not None or r is not None or s is not None:
            raise ref.error("a node has either matrix or translation/rotation/scale, not both")
        m = np.asarray(matrix, dtype=np.float64).reshape(4, 4).T  # column-major
        if not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0], atol=1e-6):
            raise ref.error(f"matrix is not affine: last row {m[3].tolist()}", "matrix")
        trans, rot, scl = transform.to_trs(m)
        rebuilt = transform.from_trs(trans, rot, scl)
        if np.max(np.abs(rebuilt - m)) > SHEAR_TOLERANCE * max(1.0, float(np.max(np.abs(m)))):
            warnings.warn(
                f"{ref.file}:{ref.pointer}/matrix: matrix has shear; its TRS decomposition "
                "drops it",
                ArmaturaWarning,
                stacklevel=5,
            )
        return trans, rot, scl, True
    rotation = np.asarray(r if r is not None else [0.0, 0.0, 0.0, 1.0])
    norm = float(np.linalg.norm(rotation))
    if norm < 1e-12:
        raise ref.error("rotation is the zero quaternion, expected a unit quaternion", "rotation")
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        warnings.warn(
            f"{ref.file}:{ref.pointer}/rotation: quaternion of length {norm:.6g} normalized",
            ArmaturaWarning,
            stacklevel=5,
        )
    return (
        np.asarray(t if t is not None else [0.0, 0.0, 0.0]),
        quat.normalize(rotation),
        np.asarray(s if s is not None else [1.0, 1.0, 1.0]),
        False,
    )


def read_nodes(doc: Ref, mesh_count: int, skin_count: int) -> Nodes:
    """Every node, with parents derived from ``children`` and checked for cycles."""
    refs = doc.objects("nodes")
    n = len(refs)
    parents = [-1] * n
    claimed: list[str] = [""] * n  # the pointer that made each node a child
    trs = []
    for i, ref in enumerate(refs):
        for k, child in enumerate(ref.indices("children", n, "nodes")):
            where = f"{ref.pointer}/children/{k}"
            if child == i:
                raise ref.error(f"node {i} lists itself as a child", ("children", k))
            if parents[child] >= 0:
                raise ParseError(
                    doc.file,
                    f"node {child} already has parent {parents[child]} (at {claimed[child]}); "
                    "a node has at most one parent",
                    pointer=where,
                )
            parents[child] = i
            claimed[child] = where
        trs.append(_trs(ref, i))
    _check_cycles(doc, parents, claimed)
    weights = [ref.numbers("weights") for ref in refs]
    return Nodes(
        refs=refs,
        parents=parents,
        translation=np.array([x[0] for x in trs]).reshape(n, 3),
        rotation=np.array([x[1] for x in trs]).reshape(n, 4),
        scale=np.array([x[2] for x in trs]).reshape(n, 3),
        names=[ref.string("name") for ref in refs],
        mesh=[ref.index("mesh", mesh_count, "meshes") for ref in refs],
        skin=[ref.index("skin", skin_count, "skins") for ref in refs],
        weights=weights,
        matrix=[x[3] for x in trs],
    )


def _check_cycles(doc: Ref, parents: list[int], claimed: list[str]) -> None:
    """Every node must reach a root; with one parent each, the others sit on cycles."""
    reaches_root = [False] * len(parents)
    for start in range(len(parents)):
        path: list[int] = []
        on_path: set[int] = set()
        j = start
        while j >= 0 and not reaches_root[j] and j not in on_path:
            path.append(j)
            on_path.add(j)
            j = parents[j]
        if j in on_path:
            cycle = path[path.index(j) :]
            k = cycle.index(min(cycle))
            cycle = cycle[k:] + cycle[:k]
            chain = " -> ".join(map(str, [*cycle, cycle[0]]))
            raise ParseError(
                doc.file,
                f"node {cycle[0]} is its own ancestor ({chain}, child -> parent)",
                pointer=claimed[cycle[0]],
            )
        for p in path:
            reaches_root[p] = True


def read_scenes(doc: Ref, parents: list[int]) -> tuple[tuple[tuple[int, ...], ...], int | None]:
    """``(root nodes of every scene, default scene)``; scene nodes must be roots."""
    scenes = []
    for ref in doc.objects("scenes"):
        roots = ref.indices("nodes", len(parents), "nodes")
        for k, node in enumerate(roots):
            if parents[node] >= 0:
                raise ref.error(
                    f"node {node} is a child of node {parents[node]}; scene nodes must be roots",
                    ("nodes", k),
                )
        scenes.append(tuple(roots))
    scene = doc.index("scene", len(scenes), "scenes")
    return tuple(scenes), scene


def unique_names(names: list[str | None]) -> list[str]:
    """Joint names for the nodes: the node's name, ``node<i>`` when unnamed (or empty), and
    ``<name>.<i>`` for a name already taken (``i`` is the glTF node index)."""
    out: list[str] = []
    taken: set[str] = set()
    wanted = [name if name else f"node{i}" for i, name in enumerate(names)]
    for i, name in enumerate(wanted):
        candidate = name
        while candidate in taken:
            candidate = f"{candidate}.{i}"
        taken.add(candidate)
        out.append(candidate)
    return out
