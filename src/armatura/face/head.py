"""The procedural head that ships with armatura: a stylized, rigged, morphable face mesh.

:func:`procedural_head` builds it in pure numpy, deterministically, in well under a second: a
deformed ellipsoid skull with jaw, chin, nose, brow ridge and cheeks, a mouth slit with lips and a
mouth bag (teeth, dark cavity, tongue floor), eye rims whose lids cover separate eyeball spheres,
and a neck down to the head joint at the origin. Meters, +Y up, facing +Z, the character's left
on +X (glTF). About 0.25 m from the neck base to the crown, 0.21 m from chin to crown.

Morph targets: the 52 ARKit blendshapes (:data:`~armatura.face.arkit.ARKIT_BLENDSHAPES`, built in
:mod:`armatura.face.head_targets`), then the 15 Oculus visemes as ``"viseme_" + name``, each the
weighted sum of ARKit targets given by :data:`~armatura.face.visemes.OCULUS_ARKIT`
(``viseme_sil`` is all zeros). Position and normal targets are deltas, as glTF stores them; a
normal delta is the normal of the fully applied target minus the rest normal.

Skin: joints ``head`` (at the neck base), ``eyeLeft`` and ``eyeRight`` (at the eyeball centres,
relative to ``head``); skin, lips and mouth follow ``head`` fully, each eyeball its eye joint.
Triangles wind counter-clockwise seen from outside. The surface is closed except for the two eye
rims (:attr:`Head.eye_loops`); each eyeball is a closed sphere. Geometry: head_mesh.py.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.face.arkit import ARKIT_BLENDSHAPES
from armatura.face.head_mesh import PART_EYE_LEFT, PART_EYE_RIGHT, REGIONS, build_rig
from armatura.face.head_targets import arkit_deltas
from armatura.face.visemes import OCULUS_ARKIT, VISEME_SETS

__all__ = ["REGIONS", "REGION_COLORS", "Head", "procedural_head", "vertex_normals"]

Int = NDArray[np.int32]

#: sRGB colour of each region in :data:`REGIONS` (rendering and the ``vertex_colors``)
REGION_COLORS: dict[str, str] = {
    "skin": "#e3b08f",
    "lips": "#b9535a",
    "eye_white": "#f3f1ea",
    "iris": "#3468b0",
    "pupil": "#151515",
    "teeth": "#efebdf",
    "mouth": "#3a1215",
    "tongue": "#c0606a",
}


@dataclass(frozen=True, slots=True)
class Head:
    """A triangle mesh with morph targets and a three-joint skin; validated on construction.

    ``region[v]`` indexes :data:`REGIONS`; ``vertex_colors`` are its :data:`REGION_COLORS` in
    [0, 1]. ``mouth_loop`` is the closed rim of the mouth opening (upper lip from the right
    corner, then the lower lip back), ``eye_loops[k]`` the rim of eye ``k`` (0 left, 1 right),
    the only boundary of the mesh."""

    positions: Float
    normals: Float
    indices: Int
    target_names: tuple[str, ...]
    target_positions: Float
    target_normals: Float
    joint_names: tuple[str, ...]
    joint_parents: tuple[int, ...]
    joint_translations: Float
    joints: NDArray[np.int32]
    weights: Float
    region: NDArray[np.int8]
    vertex_colors: Float
    mouth_loop: Int
    eye_loops: Int

    def __post_init__(self) -> None:
        v = self.positions.shape[0]
        m = len(self.target_names)
        shapes: dict[str, tuple[NDArray[Any], tuple[int, ...]]] = {
            "positions": (self.positions, (v, 3)),
            "normals": (self.normals, (v, 3)),
            "target_positions": (self.target_positions, (m, v, 3)),
            "target_normals": (self.target_normals, (m, v, 3)),
            "joint_translations": (self.joint_translations, (len(self.joint_names), 3)),
            "joints": (self.joints, (v, 4)),
            "weights": (self.weights, (v, 4)),
            "region": (self.region, (v,)),
            "vertex_colors": (self.vertex_colors, (v, 3)),
        }
        for name, (arr, shape) in shapes.items():
            if np.shape(arr) != shape:
                raise ValidationError(f"head.{name}: expected shape {shape}, got {np.shape(arr)}")
        idx = np.asarray(self.indices)
        if idx.ndim != 1 or idx.size % 3 or idx.size == 0:
            raise ValidationError(f"head.indices: expected shape (3F,), got {idx.shape}")
        if idx.min() < 0 or idx.max() >= v:
            raise ValidationError(
                f"head.indices: expected vertex ids in [0, {v}), got out of range"
            )
        if len(set(self.target_names)) != m:
            raise ValidationError("head.target_names: expected unique names, got duplicates")
        if len(self.joint_parents) != len(self.joint_names):
            raise ValidationError(
                f"head.joint_parents: expected {len(self.joint_names)} parents, "
                f"got {len(self.joint_parents)}"
            )
        if self.joints.min() < 0 or self.joints.max() >= len(self.joint_names):
            raise ValidationError("head.joints: expected joint ids of joint_names")

    @property
    def triangles(self) -> Int:
        """``indices`` as ``(F, 3)``."""
        return self.indices.reshape(-1, 3)


def vertex_normals(positions: Float, triangles: Int) -> Float:
    """Area-weighted unit vertex normals ``(V, 3)`` of ``positions (V, 3)`` and ``(F, 3)`` ids."""
    a, b, c = (positions[triangles[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)  # length = twice the area
    out = np.zeros_like(positions)
    for k in range(3):
        np.add.at(out, triangles[:, k], face)
    length = np.linalg.norm(out, axis=-1, keepdims=True)
    return out / np.where(length > 0.0, length, 1.0)


def procedural_head(*, resolution: int = 72) -> Head:
    """Build the head. ``resolution`` is the number of grid columns around the skull (even, in
    [32, 160]); 72 gives about 4.2k vertices and 8.3k triangles."""
    if (
        not isinstance(resolution, int | np.integer)
        or isinstance(resolution, bool)
        or not 32 <= resolution <= 160
        or resolution % 2
    ):
        raise ValidationError(
            f"resolution: expected an even integer in [32, 160], got {resolution!r}"
        )
    rig = build_rig(int(resolution))
    tri = rig.indices
    arkit = arkit_deltas(rig)
    names = VISEME_SETS["oculus"]
    index = {n: k for k, n in enumerate(ARKIT_BLENDSHAPES)}
    visemes = np.zeros((len(names), *rig.positions.shape))
    for k, name in enumerate(names):
        for shape, w in OCULUS_ARKIT[name].items():
            visemes[k] += w * arkit[index[shape]]
    deltas = np.concatenate([arkit, visemes])
    normals = vertex_normals(rig.positions, tri)
    target_normals = np.empty_like(deltas)
    for m in range(len(deltas)):  # one target at a time keeps the memory at one mesh copy
        target_normals[m] = vertex_normals(rig.positions + deltas[m], tri) - normals
    eye = (rig.part == PART_EYE_LEFT) | (rig.part == PART_EYE_RIGHT)
    target_normals[:, eye] = 0.0
    joints = np.zeros((len(rig.positions), 4), np.int32)
    joints[rig.part == PART_EYE_LEFT, 0] = 1
    joints[rig.part == PART_EYE_RIGHT, 0] = 2
    weights = np.zeros((len(rig.positions), 4))
    weights[:, 0] = 1.0
    palette = np.array([_rgb(REGION_COLORS[r]) for r in REGIONS])
    return Head(
        positions=rig.positions,
        normals=normals,
        indices=tri.reshape(-1).astype(np.int32),
        target_names=(*ARKIT_BLENDSHAPES, *(f"viseme_{n}" for n in names)),
        target_positions=deltas,
        target_normals=target_normals,
        joint_names=("head", "eyeLeft", "eyeRight"),
        joint_parents=(-1, 0, 0),
        joint_translations=np.concatenate([np.zeros((1, 3)), rig.eye_centres]),
        joints=joints,
        weights=weights,
        region=rig.region,
        vertex_colors=palette[rig.region],
        mouth_loop=rig.mouth_loop,
        eye_loops=rig.eye_loops,
    )


def _rgb(color: str) -> tuple[float, float, float]:
    return (int(color[1:3], 16) / 255.0, int(color[3:5], 16) / 255.0, int(color[5:7], 16) / 255.0)
