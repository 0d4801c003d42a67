"""A marker set as data: optical markers (a Plug-in-Gait-like set of 40) riding on the joints
of the humanoid bone map (:mod:`armatura.skeleton.bone_map`).

Each :class:`MarkerSpec` names the marker, the humanoid ``role`` whose joint it rides on, a
``reference`` pair of roles whose rest distance is the segment length ``L``, and an
``offset`` in units of ``L`` along the rest frame's body axes (x to the character's left, y
up, z forward: armatura's +Y-up, +Z-forward frame). :func:`place_markers` turns the specs into
per-joint offsets for one skeleton: ``offset_local = R_rest^T (L * offset)``, with ``R_rest``
the joint's rest model rotation, so the marker sits at ``M_joint @ [offset_local, 1]`` in any
pose (rigid on its joint). An optional role the skeleton lacks falls back to the role below it
(``upperChest -> chest -> spine``, ``neck -> head``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.skeleton.bone_map import BoneMap, find_bone_map
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.skeleton import Skeleton

__all__ = ["MARKERS", "MarkerSpec", "PlacedMarkers", "place_markers"]

_FALLBACK = {"upperChest": "chest", "chest": "spine", "neck": "head"}
_HIPS = ("leftUpperLeg", "rightUpperLeg")


@dataclass(frozen=True, slots=True)
class MarkerSpec:
    """One marker: ``name``, the ``role`` it rides on, the ``reference`` roles whose rest
    distance is its segment length, and its ``offset`` (x left, y up, z forward) in lengths."""

    name: str
    role: str
    reference: tuple[str, str]
    offset: tuple[float, float, float]


def _sided() -> list[MarkerSpec]:
    out = []
    for side, s in (("L", 1.0), ("R", -1.0)):
        w = "left" if s > 0 else "right"
        thigh = (f"{w}UpperLeg", f"{w}LowerLeg")
        shank = (f"{w}LowerLeg", f"{w}Foot")
        arm = (f"{w}UpperArm", f"{w}LowerArm")
        fore = (f"{w}LowerArm", f"{w}Hand")
        rows = [
            ("ASI", "hips", _HIPS, (0.6 * s, 0.3, 0.5)),
            ("PSI", "hips", _HIPS, (0.3 * s, 0.4, -0.5)),
            ("THI", f"{w}UpperLeg", thigh, (0.15 * s, -0.5, 0.05)),
            ("KNE", f"{w}LowerLeg", shank, (0.12 * s, 0.0, 0.0)),
            ("TIB", f"{w}LowerLeg", shank, (0.15 * s, -0.5, 0.05)),
            ("ANK", f"{w}Foot", shank, (0.12 * s, 0.0, 0.0)),
            ("HEE", f"{w}Foot", shank, (0.0, -0.05, -0.2)),
            ("TOE", f"{w}Foot", shank, (0.0, -0.1, 0.35)),
            ("SHO", f"{w}UpperArm", arm, (0.05 * s, 0.2, 0.0)),
            ("UPA", f"{w}UpperArm", arm, (0.2 * s, -0.5, -0.1)),
            ("ELB", f"{w}LowerArm", fore, (0.1 * s, 0.0, -0.15)),
            ("FRM", f"{w}LowerArm", fore, (0.15 * s, -0.5, 0.1)),
            ("WRA", f"{w}Hand", fore, (0.05 * s, 0.0, 0.12)),
            ("WRB", f"{w}Hand", fore, (0.05 * s, 0.0, -0.12)),
            ("FIN", f"{w}Hand", fore, (0.0, -0.35, 0.0)),
            ("FHD", "head", _HIPS, (0.35 * s, 0.6, 0.45)),
            ("BHD", "head", _HIPS, (0.35 * s, 0.6, -0.45)),
        ]
        out += [MarkerSpec(side + name, role, ref, off) for name, role, ref, off in rows]
    return out


#: A Plug-in-Gait-like marker set: 17 per side and 6 on the trunk (40 markers).
MARKERS: tuple[MarkerSpec, ...] = (
    *_sided(),
    MarkerSpec("C7", "upperChest", _HIPS, (0.0, 0.5, -0.5)),
    MarkerSpec("CLAV", "upperChest", _HIPS, (0.0, 0.4, 0.45)),
    MarkerSpec("STRN", "chest", _HIPS, (0.0, 0.0, 0.6)),
    MarkerSpec("T10", "chest", _HIPS, (0.0, 0.0, -0.6)),
    MarkerSpec("RBAK", "upperChest", _HIPS, (-0.5, -0.2, -0.5)),
    MarkerSpec("LBAK", "chest", _HIPS, (0.5, 0.3, -0.55)),
)


@dataclass(frozen=True, slots=True)
class PlacedMarkers:
    """A marker set placed on one skeleton: ``labels (M)``, the ``joints (M,)`` (int32) they
    ride on and ``offsets (M, 3)`` meters in each joint's local frame."""

    labels: tuple[str, ...]
    joints: NDArray[np.int32]
    offsets: Float


def _joint(bone_map: BoneMap, role: str) -> int:
    while bone_map.get(role) is None and role in _FALLBACK:
        role = _FALLBACK[role]
    return bone_map[role]


def place_markers(
    skeleton: Skeleton,
    markers: tuple[MarkerSpec, ...] = MARKERS,
    *,
    bone_map: BoneMap | None = None,
) -> PlacedMarkers:
    """The markers ``markers`` placed on ``skeleton`` (see the module docstring)."""
    if not markers:
        raise ValidationError("markers: expected at least one MarkerSpec, got none")
    bones = find_bone_map(skeleton) if bone_map is None else bone_map
    rest = local_to_model(skeleton)
    joints, offsets = [], []
    for spec in markers:
        if not isinstance(spec, MarkerSpec):
            raise ValidationError(f"markers: expected MarkerSpec items, got {spec!r}")
        j = _joint(bones, spec.role)
        a, b = (rest[_joint(bones, r), :3, 3] for r in spec.reference)
        length = float(np.linalg.norm(a - b))
        world = length * np.asarray(spec.offset, dtype=np.float64)
        joints.append(j)
        offsets.append(rest[j, :3, :3].T @ world)
    labels = tuple(spec.name for spec in markers)
    if len(set(labels)) != len(labels):
        raise ValidationError("markers: expected distinct marker names")
    return PlacedMarkers(labels, np.asarray(joints, dtype=np.int32), np.asarray(offsets))
