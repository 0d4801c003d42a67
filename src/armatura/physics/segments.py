"""Body segments of a human: mass fractions, capsule radii, and the inertia of a capsule.

**Masses.** :data:`SEGMENT_MASS` is de Leva's adjustment of Zatsiorsky-Seluyanov's segment
inertia parameters (de Leva P., *Adjustments to Zatsiorsky-Seluyanov's segment inertia
parameters*, J. Biomech. 29(9), 1996, table 4, males): each segment's share of the total body
mass. A ragdoll body belongs to the segment of its bone-map role (:data:`ROLE_SEGMENT`; a body
without a role to the segment of its nearest ancestor with one); a segment's mass is split
between its bodies in proportion to their capsule volumes. The trunk is de Leva's lower trunk
(the hips body) plus his middle and upper trunk (every other trunk body: spine, chest, upper
chest, clavicles), so a rig with one spine joint or four gets the same trunk mass.

**Radii.** :data:`ROLE_RADIUS` gives each role's capsule radius as a fraction of the standing
height (the rest skeleton's extent along +Y), chosen so a 1.75 m figure gets a 10.5 cm pelvis,
a 4.4 cm upper arm and a 6.3 cm thigh (about the mid-segment girths of de Leva's subjects,
divided by 2 pi).
"""

from __future__ import annotations

from collections.abc import Mapping
from math import pi

import numpy as np

from armatura._checks import Float

__all__ = [
    "LEAF_LENGTH",
    "ROLE_RADIUS",
    "ROLE_SEGMENT",
    "SEGMENT_MASS",
    "capsule_inertia",
    "capsule_volume",
]

SEGMENT_MASS: Mapping[str, float] = {
    "head": 0.0694,
    "lower_trunk": 0.1117,
    "trunk": 0.1633 + 0.1596,
    "upper_arm": 0.0271,
    "forearm": 0.0162,
    "hand": 0.0061,
    "thigh": 0.1416,
    "shank": 0.0433,
    "foot": 0.0137,
}
"""Share of the total mass per segment (de Leva 1996, males); sided segments count once per
side, so the shares sum to one over a whole body."""

_SIDED = {
    "shoulder": ("trunk", 0.025),
    "upperArm": ("upper_arm", 0.025),
    "lowerArm": ("forearm", 0.02),
    "hand": ("hand", 0.018),
    "upperLeg": ("thigh", 0.036),
    "lowerLeg": ("shank", 0.027),
    "foot": ("foot", 0.022),
    "toes": ("foot", 0.016),
}
_MID = {
    "hips": ("lower_trunk", 0.06),
    "spine": ("trunk", 0.055),
    "chest": ("trunk", 0.06),
    "upperChest": ("trunk", 0.06),
    "neck": ("head", 0.03),
    "head": ("head", 0.055),
}
ROLE_SEGMENT: Mapping[str, str] = {
    **{r: v[0] for r, v in _MID.items()},
    **{side + p[0].upper() + p[1:]: v[0] for p, v in _SIDED.items() for side in ("left", "right")},
}
"""The segment of every bone-map role."""

ROLE_RADIUS: Mapping[str, float] = {
    **{r: v[1] for r, v in _MID.items()},
    **{side + p[0].upper() + p[1:]: v[1] for p, v in _SIDED.items() for side in ("left", "right")},
}
"""Capsule radius per role, as a fraction of the standing height."""

LEAF_LENGTH: Mapping[str, float] = {
    "head": 0.12,
    "hand": 0.09,
    "toes": 0.03,
    "foot": 0.12,
}
"""Capsule length of a role whose joint is a leaf (no child to reach), as a fraction of the
standing height, along its incoming bone (the built-in humanoid's hands, head and toes)."""


def capsule_volume(radius: Float, length: Float) -> Float:
    """Volume of capsules of ``radius`` whose cylinder is ``length`` long (``(...)`` arrays)."""
    r, h = np.asarray(radius, dtype=np.float64), np.asarray(length, dtype=np.float64)
    return pi * r**2 * h + 4.0 / 3.0 * pi * r**3


def capsule_inertia(mass: Float, radius: Float, length: Float) -> Float:
    """Principal moments ``(..., 3)`` of solid capsules about their centre: ``(transverse,
    transverse, axial)``, the cylinder along the third axis.

    Cylinder ``m_c (h^2 / 12 + r^2 / 4)`` plus two hemispheres ``m_s (2 r^2 / 5 + h^2 / 4 + 3 h
    r / 8)`` across, ``m_c r^2 / 2 + m_s 2 r^2 / 5`` along, the masses split by volume."""
    m = np.asarray(mass, dtype=np.float64)
    r, h = np.asarray(radius, dtype=np.float64), np.asarray(length, dtype=np.float64)
    vc, vs = pi * r**2 * h, 4.0 / 3.0 * pi * r**3
    mc, ms = m * vc / (vc + vs), m * vs / (vc + vs)
    across = mc * (h**2 / 12 + r**2 / 4) + ms * (2 * r**2 / 5 + h**2 / 4 + 3 * h * r / 8)
    along = mc * r**2 / 2 + ms * 2 * r**2 / 5
    return np.stack([across, across, along], axis=-1)
