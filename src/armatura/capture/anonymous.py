"""The anonymous body: any capture on one neutral figure of average proportions.

A body's size and proportions identify a person as surely as a face (height, arm length, hip
width are what a re-identification model keys on first). :func:`neutral_body` is the figure
every capture is retargeted onto when users should not be recognisable by their size: the
joint layout of :func:`armatura.motion.humanoid_skeleton` (facing +Z, arms down, toes on
``y = 0``) with every length from one anthropometric table, :data:`PROPORTIONS`, fractions
of stature from Drillis and Contini (1966) as Winter (2009, *Biomechanics and Motor Control
of Human Movement*, fig. 4.1) prints them, at :data:`NEUTRAL_HEIGHT` (1.70 m, a round figure
between the adult male and female means of the ANSUR II survey, about 1.76 and 1.63 m).

What stays the person's is the gait, which the retarget keeps by construction: the timing
(cadence), the rotations (arm swing, posture) and the travel scaled by the ratio of leg
lengths (stride per leg length). :mod:`armatura.capture.gait_features` measures how much of
each is kept.
"""

from __future__ import annotations

from types import MappingProxyType

import numpy as np

from armatura._checks import positive
from armatura.skeleton import Skeleton

__all__ = ["NEUTRAL_HEIGHT", "PROPORTIONS", "neutral_body"]

#: Stature of the neutral body (m).
NEUTRAL_HEIGHT = 1.70

#: Fractions of stature (Drillis & Contini 1966; Winter 2009 fig. 4.1): heights above the
#: floor (hip: the greater trochanter / hip joint; knee; ankle; shoulder joint; chin; eye),
#: widths (between the shoulder joints, between the hip joints) and segment lengths.
PROPORTIONS = MappingProxyType({
    "hip": 0.530, "knee": 0.285, "ankle": 0.039, "shoulder": 0.818, "chin": 0.870,
    "shoulder_width": 0.259, "hip_width": 0.191, "upper_arm": 0.186, "forearm": 0.146,
    "hand": 0.108, "foot": 0.152,
})  # fmt: skip


def neutral_body(height: float = NEUTRAL_HEIGHT) -> Skeleton:
    """The neutral figure ``height`` m tall (module docstring): joints ``Hips, Spine, Chest,
    Neck, Head, HeadTop`` and per side ``Shoulder, UpperArm, LowerArm, Hand, UpperLeg,
    LowerLeg, Foot, Toes`` (``LeftHand``, ...), the hips at hip-joint height between the
    upper legs, the toes (ball of the foot) on the floor."""
    h = positive(height, "height")
    r = PROPORTIONS
    hip, shoulder, chin = r["hip"] * h, r["shoulder"] * h, r["chin"] * h
    trunk = shoulder - hip
    ball = 0.5 * r["foot"] * h  # the ball of the foot ahead of the ankle
    joints: list[tuple[str, str | None, tuple[float, float, float]]] = [
        ("Hips", None, (0.0, hip, 0.0)),
        ("Spine", "Hips", (0.0, 0.30 * trunk, 0.0)),
        ("Chest", "Spine", (0.0, 0.35 * trunk, 0.0)),
        ("Neck", "Chest", (0.0, 0.35 * trunk, 0.0)),
        ("Head", "Neck", (0.0, chin - shoulder, 0.0)),
        ("HeadTop", "Head", (0.0, h - chin, 0.0)),
    ]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        joints += [
            (f"{side}Shoulder", "Chest", (sign * 0.02 * h, 0.35 * trunk, 0.0)),
            (
                f"{side}UpperArm",
                f"{side}Shoulder",
                (sign * (r["shoulder_width"] / 2 - 0.02) * h, 0.0, 0.0),
            ),
            (f"{side}LowerArm", f"{side}UpperArm", (0.0, -r["upper_arm"] * h, 0.0)),
            (f"{side}Hand", f"{side}LowerArm", (0.0, -r["forearm"] * h, 0.0)),
            (f"{side}HandEnd", f"{side}Hand", (0.0, -r["hand"] * h, 0.0)),
        ]
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        joints += [
            (f"{side}UpperLeg", "Hips", (sign * r["hip_width"] / 2 * h, 0.0, 0.0)),
            (f"{side}LowerLeg", f"{side}UpperLeg", (0.0, -(r["hip"] - r["knee"]) * h, 0.0)),
            (f"{side}Foot", f"{side}LowerLeg", (0.0, -(r["knee"] - r["ankle"]) * h, 0.0)),
            (f"{side}Toes", f"{side}Foot", (0.0, -r["ankle"] * h, ball)),
        ]
    names = tuple(j[0] for j in joints)
    lookup = {n: i for i, n in enumerate(names)}
    parents = np.array([-1 if p is None else lookup[p] for _, p, _ in joints], dtype=np.int32)
    return Skeleton.from_offsets(names, parents, np.array([o for _, _, o in joints]))
