"""The plain data a glTF 2.0 file becomes (and what the writer takes): :class:`Asset`.

No parsing here (see :mod:`armatura.io.gltf.reader`) and no evaluation (see
:mod:`armatura.scene.evaluate`): only validated arrays, in armatura's conventions (float64,
int32 indices, quaternions x, y, z, w, meters).

The node hierarchy is an ordinary :class:`~armatura.skeleton.Skeleton` over **every** node of
the file, reordered depth-first: ``joint_of_node[i]`` is the skeleton joint of glTF node ``i``
and ``node_of_joint[j]`` the inverse. Joint names are the node names made unique (unnamed nodes
become ``node<i>``; a repeated name gets ``.<i>`` appended), and clip channels bind to those
names, so ``armatura.anim.sample(clip, asset.skeleton, times)`` poses every node at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.anim.clip import Clip
from armatura.errors import ValidationError
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Asset", "Mesh", "MorphTarget", "Primitive", "Skin"]

Int = NDArray[np.int32]


def _optional(x: ArrayLike | None, name: str, shape: tuple[int, ...]) -> Float | None:
    if x is None:
        return None
    arr = as_float(x, name)
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    return arr


@dataclass(frozen=True, slots=True)
class MorphTarget:
    """Per-vertex displacements of one morph target (``(V, 3)``, normals optional)."""

    positions: Float
    normals: Float | None = None


@dataclass(frozen=True, slots=True)
class Primitive:
    """One drawable part of a mesh: vertex arrays (``V`` vertices) and optional indices.

    ``joints`` / ``weights`` are ``(V, I)`` with ``I`` = 4 per JOINTS_n / WEIGHTS_n set
    (JOINTS_0 and JOINTS_1 side by side give ``I = 8``). ``mode`` is glTF's primitive mode
    (4 = triangles). ``colors`` are COLOR_0, linear RGB or RGBA in [0, 1], ``(V, 3)`` or
    ``(V, 4)``.
    """

    positions: Float
    indices: Int | None = None
    normals: Float | None = None
    joints: Int | None = None
    weights: Float | None = None
    targets: tuple[MorphTarget, ...] = ()
    mode: int = 4
    colors: Float | None = None

    def __post_init__(self) -> None:
        pos = as_float(self.positions, "positions", (3,))
        if pos.ndim != 2 or not np.all(np.isfinite(pos)):
            raise ValidationError(f"positions: expected finite (V, 3), got {pos.shape}")
        v = pos.shape[0]
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "normals", _optional(self.normals, "normals", (v, 3)))
        if self.colors is not None:
            width = np.shape(self.colors)[-1] if np.ndim(self.colors) == 2 else 3
            colors = _optional(self.colors, "colors", (v, width))
            if width not in (3, 4) or colors is None or colors.min() < 0 or colors.max() > 1:
                raise ValidationError(f"colors: expected (V={v}, 3 or 4) values in [0, 1]")
            object.__setattr__(self, "colors", colors)
        if (self.joints is None) != (self.weights is None):
            raise ValidationError("joints and weights: give both or neither")
        if self.joints is not None:
            joints = np.asarray(self.joints)
            if (
                joints.ndim != 2
                or joints.shape[0] != v
                or not np.issubdtype(joints.dtype, np.integer)
            ):
                raise ValidationError(f"joints: expected integer (V={v}, I), got {joints.shape}")
            if np.any(joints < 0):
                raise ValidationError("joints: expected indices >= 0")
            object.__setattr__(self, "joints", joints.astype(np.int32))
            object.__setattr__(self, "weights", _optional(self.weights, "weights", joints.shape))
        if self.indices is not None:
            idx = np.asarray(self.indices)
            if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
                raise ValidationError(f"indices: expected a 1-D integer array, got {idx.shape}")
            if idx.size and (idx.min() < 0 or idx.max() >= v):
                raise ValidationError(f"indices: expected values in 0..{v - 1}")
            object.__setattr__(self, "indices", idx.astype(np.int32))
        targets = tuple(self.targets)
        for m, t in enumerate(targets):
            if not isinstance(t, MorphTarget):
                raise ValidationError(f"targets[{m}]: expected a MorphTarget")
            _optional(t.positions, f"targets[{m}].positions", (v, 3))
            _optional(t.normals, f"targets[{m}].normals", (v, 3))
        object.__setattr__(self, "targets", targets)

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])


@dataclass(frozen=True, slots=True)
class Mesh:
    """Primitives sharing one set of morph targets; ``weights (M,)`` are the default weights."""

    name: str
    primitives: tuple[Primitive, ...]
    weights: Float = field(default_factory=lambda: np.zeros(0))
    target_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        prims = tuple(self.primitives)
        if not prims:
            raise ValidationError(f"mesh {self.name!r}: expected at least one primitive")
        counts = {len(p.targets) for p in prims}
        if len(counts) != 1:
            raise ValidationError(f"mesh {self.name!r}: primitives have different target counts")
        m = counts.pop()
        weights = as_float(self.weights, "weights") if np.size(self.weights) else np.zeros(m)
        if weights.shape != (m,):
            raise ValidationError(f"mesh {self.name!r}: expected {m} default weights")
        object.__setattr__(self, "primitives", prims)
        object.__setattr__(self, "weights", weights)

    @property
    def target_count(self) -> int:
        return len(self.primitives[0].targets)


@dataclass(frozen=True, slots=True)
class Skin:
    """``joints`` (glTF node indices) and their inverse bind matrices ``(J, 4, 4)``."""

    name: str
    joints: Int
    inverse_bind: Float
    skeleton: int | None = None

    def __post_init__(self) -> None:
        joints = np.asarray(self.joints, dtype=np.int32)
        ibm = as_float(self.inverse_bind, "inverse_bind", (4, 4))
        if joints.ndim != 1 or joints.size == 0 or ibm.shape != (joints.size, 4, 4):
            raise ValidationError(
                f"skin {self.name!r}: expected J joints and (J, 4, 4) inverse bind matrices, "
                f"got {joints.shape} and {ibm.shape}"
            )
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "inverse_bind", ibm)


@dataclass(frozen=True, slots=True)
class Asset:
    """A whole glTF asset in armatura's terms (see the module docstring)."""

    name: str
    skeleton: Skeleton
    node_of_joint: Int
    meshes: tuple[Mesh, ...] = ()
    skins: tuple[Skin, ...] = ()
    node_mesh: tuple[int | None, ...] = ()
    node_skin: tuple[int | None, ...] = ()
    node_weights: tuple[Float | None, ...] = ()
    node_names: tuple[str | None, ...] = ()
    clips: tuple[Clip, ...] = ()
    scenes: tuple[tuple[int, ...], ...] = ()
    scene: int | None = None

    def __post_init__(self) -> None:
        n = len(self.skeleton)
        order = np.asarray(self.node_of_joint, dtype=np.int32)
        if order.shape != (n,) or sorted(order.tolist()) != list(range(n)):
            raise ValidationError(f"node_of_joint: expected a permutation of 0..{n - 1}")
        object.__setattr__(self, "node_of_joint", order)
        for name in ("node_mesh", "node_skin", "node_weights", "node_names"):
            value = tuple(getattr(self, name)) or (None,) * n
            if len(value) != n:
                raise ValidationError(
                    f"{name}: expected one entry per node ({n}), got {len(value)}"
                )
            object.__setattr__(self, name, value)
        for i, m in enumerate(self.node_mesh):
            if m is not None and not 0 <= m < len(self.meshes):
                raise ValidationError(f"node_mesh[{i}]: mesh {m} out of range")
        for i, s in enumerate(self.node_skin):
            if s is not None and not 0 <= s < len(self.skins):
                raise ValidationError(f"node_skin[{i}]: skin {s} out of range")
        for k, skin in enumerate(self.skins):
            if skin.joints.size and (skin.joints.min() < 0 or skin.joints.max() >= n):
                raise ValidationError(f"skins[{k}]: joint node index out of range")
        object.__setattr__(self, "meshes", tuple(self.meshes))
        object.__setattr__(self, "skins", tuple(self.skins))
        object.__setattr__(self, "clips", tuple(self.clips))

    @property
    def node_count(self) -> int:
        return len(self.skeleton)

    @property
    def joint_of_node(self) -> Int:
        """Skeleton joint of every glTF node (the inverse of ``node_of_joint``)."""
        inverse = np.empty_like(self.node_of_joint)
        inverse[self.node_of_joint] = np.arange(self.node_of_joint.size, dtype=np.int32)
        return inverse

    def node_parent(self, node: int) -> int:
        """glTF index of the parent of glTF node ``node`` (-1 for a root)."""
        p = int(self.skeleton.parents[self.joint_of_node[node]])
        return -1 if p < 0 else int(self.node_of_joint[p])

    def clip(self, key: str | int | None = None) -> tuple[int, Clip]:
        """``(index, clip)`` by name or index (default: the first)."""
        if not self.clips:
            raise ValidationError(f"{self.name}: the asset has no animations")
        if key is None:
            return 0, self.clips[0]
        for i, c in enumerate(self.clips):
            if str(key) == c.name or str(key) == str(i):
                return i, c
        names = ", ".join(f"{i} {c.name!r}" for i, c in enumerate(self.clips))
        raise ValidationError(f"clip: no clip {key!r}; this file has {names}")
