"""The 52 ARKit morph targets of the procedural head, as smooth displacement fields.

Each target is a sum of a few compactly supported falloffs (:func:`~armatura.face.head_mesh.bump`
and flat-topped ellipses) around facial landmarks, times a displacement or a rotation:

- ``jawOpen`` rotates the lower face (everything under the mouth slit, fading towards the neck,
  the ears and the back) by 0.32 rad about the jaw hinge axis (+X through the hinge);
  ``jawForward``, ``jawLeft``/``Right`` translate the same region; ``mouthClose`` undoes the
  jaw rotation on the lower lip, so ``jawOpen + mouthClose`` keeps the lips together (ARKit's
  definition).
- lids rotate about their eyeball's X axis: ``eyeBlink*`` brings the upper rim down onto the
  (slightly raised) lower rim, column by column, so the closed lid lies on the lid sphere in front
  of the eyeball; ``eyeSquint*``, ``eyeWide*`` and the ``eyeLook*`` lid follows are fractions of
  that. The eyeballs themselves turn with their joints and never move in a target.
- mouth corners (``mouthSmile*``: up and back, ``mouthFrown*``, ``mouthDimple*``,
  ``mouthStretch*``), lips (``mouthFunnel``, ``mouthPucker``: forward and narrower, ``mouthRoll*``,
  ``mouthShrug*``, ``mouthPress*``, ``mouthLowerDown*``, ``mouthUpperUp*``), brows, cheeks,
  nostrils, and ``tongueOut`` (the tongue floor of the mouth bag slides out).

Right targets are the exact mirror images (x -> -x) of the left ones: the left field is evaluated
at the mirrored mesh and its X component negated; the mesh itself is mirror-symmetric.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from armatura.face.arkit import ARKIT_BLENDSHAPES, mirror_name
from armatura.face.head_mesh import (
    EYE_Y,
    LID_RADIUS,
    MOUTH_Y,
    NOSE_Y,
    PART_BAG,
    REGIONS,
    Float,
    Rig,
    _rim_profile,
    bump,
    smoothstep,
)

__all__ = ["arkit_deltas"]

HINGE = np.array([0.0, 0.118, 0.005])
JAW_ANGLE = 0.32
MIRROR = np.array([-1.0, 1.0, 1.0])
Field = Callable[[Float], Float]
Vector = tuple[float, float, float]


def _rotate_x(rel: Float, angle: Float) -> Float:
    """``R_x(angle) rel - rel`` for per-point angles: the displacement of a rotation about +X."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.zeros_like(rel)
    out[:, 1] = (c - 1.0) * rel[:, 1] - s * rel[:, 2]
    out[:, 2] = s * rel[:, 1] + (c - 1.0) * rel[:, 2]
    return out


def _flat(p: Float, centre: tuple[float, ...], radii: tuple[float, ...], top: float) -> Float:
    """1 inside ``top`` of the ellipsoidal distance, smoothly 0 at the ellipse."""
    d = (p[:, : len(radii)] - np.asarray(centre)) / np.asarray(radii)
    return 1.0 - smoothstep(np.sqrt(np.einsum("ij,ij->i", d, d)), top, 1.0)


def _left_fields(rig: Rig) -> dict[str, Field]:
    """Displacement fields of the left and unsided targets, as functions of the positions."""
    rest = rig.positions
    ms, es = rig.mouth_side.astype(np.float64), rig.eye_side
    mouth_x = float(np.abs(rest[rig.mouth_loop, 0]).max())
    eye = rig.eye_centres[0]
    rim = rest[rig.eye_loops[0]]
    half = len(rim) // 2
    upper, lower = rim[: half + 1], np.concatenate([rim[half:], rim[:1]])
    lo, hi = float(rim[:, 0].min()), float(rim[:, 0].max())

    def rim_angle(
        points: Float,
    ) -> tuple[Float, Float]:  # angle of a rim about the eye's X axis, by x
        order = np.argsort(points[:, 0])
        beta = np.arctan2(points[:, 1] - eye[1], points[:, 2] - eye[2])
        return beta[order], points[order, 0]

    bu, xu = rim_angle(upper)
    bl, xl = rim_angle(lower)

    def gap(p: Float) -> Float:  # upper rim angle minus lower rim angle at each x
        return np.interp(p[:, 0], xu, bu) - np.interp(p[:, 0], xl, bl)

    def lids(p: Float, up: Float, low: Float) -> Float:
        """Rotate the upper lid down by ``up`` and the lower lid down by ``low`` (radians)."""
        rel = p[:, :2] - eye[:2]
        rho = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        region = (1.0 - smoothstep(rho, 0.85 * LID_RADIUS, 1.3 * LID_RADIUS)) * (p[:, 2] > eye[2])
        angle = region * np.where(es > 0, up, np.where(es < 0, low, 0.5 * (up + low)))
        return _rotate_x(p - eye, angle)

    def prof(p: Float) -> Float:
        return _rim_profile(p[:, 0], lo, hi)

    def shift(weight: Float, vector: Vector) -> Float:
        return weight[:, None] * np.asarray(vector)

    front = smoothstep(rest[:, 2], 0.02, 0.05)
    inside = np.abs(rest[:, 0]) < mouth_x - 1e-9
    lower_side = np.where(inside, ms < 0, 0.0) + np.where(ms == 0, 0.5, 0.0) * inside

    def jaw_weight(p: Float) -> Float:
        h = 0.004 + 0.6 * np.clip(np.abs(p[:, 0]) - mouth_x, 0.0, None)
        smooth = smoothstep(MOUTH_Y - p[:, 1], -h, h)
        below = np.where(inside, lower_side, smooth)
        return (
            below
            * smoothstep(p[:, 2] - HINGE[2], 0.0, 0.05)
            * smoothstep(p[:, 1], 0.02, 0.05)
            * (1.0 - smoothstep(np.abs(p[:, 0]), 0.04, 0.075))
        )

    def jaw_open(p: Float) -> Float:
        return _rotate_x(p - HINGE, JAW_ANGLE * jaw_weight(p))

    def lips(p: Float) -> Float:
        return _flat(p, (0.0, MOUTH_Y), (mouth_x * 1.3, 0.014), 0.6) * front

    def corner(p: Float) -> Float:
        return bump(p, (mouth_x, MOUTH_Y), (0.017, 0.016)) * front

    def half_lips(p: Float) -> Float:
        return bump(p, (0.5 * mouth_x, MOUTH_Y), (mouth_x * 1.05, 0.014)) * front

    def up_low(p: Float, upper_v: Vector, lower_v: Vector) -> Float:
        w = lips(p)
        return shift(w * (ms > 0), upper_v) + shift(w * (ms < 0), lower_v)

    tongue = rig.region == REGIONS.index("tongue")
    tongue_w = np.where(rig.bag_ring >= 5, 1.0, 0.5) * tongue

    def narrow(p: Float, k: float) -> Float:
        return np.stack([-k * p[:, 0], np.zeros(len(p)), np.zeros(len(p))], axis=1)

    return {
        "eyeBlinkLeft": lambda p: lids(p, 0.88 * gap(p), -0.12 * gap(p)),
        "eyeLookDownLeft": lambda p: lids(p, 0.22 * gap(p), 0.08 * gap(p)),
        "eyeLookInLeft": lambda p: shift(
            _flat(p, tuple(eye[:2]), (0.02, 0.02), 0.5), (-8e-4, 0, 0)
        ),
        "eyeLookOutLeft": lambda p: shift(
            _flat(p, tuple(eye[:2]), (0.02, 0.02), 0.5), (8e-4, 0, 0)
        ),
        "eyeLookUpLeft": lambda p: lids(p, -0.15 * prof(p), -0.06 * gap(p)),
        "eyeSquintLeft": lambda p: (
            lids(p, 0.15 * gap(p), -0.3 * gap(p))
            + shift(bump(p, (eye[0], EYE_Y - 0.02), (0.022, 0.014)) * front, (0, 0.002, 0))
        ),
        "eyeWideLeft": lambda p: lids(p, -0.28 * prof(p), 0.05 * prof(p)),
        "jawForward": lambda p: shift(jaw_weight(p), (0, 0, 0.008)),
        "jawLeft": lambda p: shift(jaw_weight(p), (0.008, 0, 0)),
        "jawOpen": jaw_open,
        "mouthClose": lambda p: -jaw_open(p) * (lips(p) * (ms < 0))[:, None],
        "mouthFunnel": lambda p: (
            up_low(p, (0, 0.003, 0.006), (0, -0.003, 0.006)) + narrow(p, 0.25) * lips(p)[:, None]
        ),
        "mouthPucker": lambda p: (
            up_low(p, (0, -0.001, 0.009), (0, 0.001, 0.009)) + narrow(p, 0.45) * lips(p)[:, None]
        ),
        "mouthLeft": lambda p: shift(
            _flat(p, (0, MOUTH_Y), (0.04, 0.03), 0.4) * front, (8e-3, 0, 0)
        ),
        "mouthSmileLeft": lambda p: shift(corner(p), (0.003, 0.006, -0.004)),
        "mouthFrownLeft": lambda p: shift(corner(p), (0.001, -0.005, 0)),
        "mouthDimpleLeft": lambda p: shift(corner(p), (0.002, 0, -0.004)),
        "mouthStretchLeft": lambda p: shift(corner(p), (0.006, -0.002, -0.002)),
        "mouthRollLower": lambda p: up_low(p, (0, 0, 0), (0, 0.0015, -0.004)),
        "mouthRollUpper": lambda p: up_low(p, (0, -0.0015, -0.004), (0, 0, 0)),
        "mouthShrugLower": lambda p: (
            up_low(p, (0, 0, 0), (0, 0.003, 0.002))
            + shift(bump(p, (0, MOUTH_Y - 0.03), (0.025, 0.02)) * front, (0, 0.002, 0.001))
        ),
        "mouthShrugUpper": lambda p: up_low(p, (0, 0.003, 0.0015), (0, 0, 0)),
        "mouthPressLeft": lambda p: (
            shift(half_lips(p) * (ms > 0), (0, -0.0012, -0.001))
            + shift(half_lips(p) * (ms < 0), (0, 0.0012, -0.001))
        ),
        "mouthLowerDownLeft": lambda p: shift(half_lips(p) * (ms < 0), (0, -0.005, 0.0005)),
        "mouthUpperUpLeft": lambda p: shift(half_lips(p) * (ms > 0), (0, 0.005, 0.0005)),
        "browDownLeft": lambda p: shift(
            bump(p, (0.028, EYE_Y + 0.021), (0.026, 0.014)) * front, (-0.0015, -0.005, -0.0005)
        ),
        "browInnerUp": lambda p: shift(
            bump(np.abs(p), (0.013, EYE_Y + 0.02), (0.016, 0.016)) * front, (0, 0.006, 0)
        ),
        "browOuterUpLeft": lambda p: shift(
            bump(p, (0.045, EYE_Y + 0.018), (0.02, 0.015)) * front, (0, 0.005, 0)
        ),
        "cheekPuff": lambda p: (
            bump(np.abs(p), (0.042, MOUTH_Y + 0.01), (0.028, 0.028))[:, None]
            * front[:, None]
            * np.stack([0.006 * np.sign(p[:, 0]), np.zeros(len(p)), np.full(len(p), 0.005)], axis=1)
        ),
        "cheekSquintLeft": lambda p: shift(
            bump(p, (0.038, EYE_Y - 0.022), (0.022, 0.016)) * front, (0, 0.004, 0.001)
        ),
        "noseSneerLeft": lambda p: shift(
            bump(p, (0.012, NOSE_Y - 0.004), (0.012, 0.014)) * front, (0.0005, 0.004, -0.0005)
        ),
        "tongueOut": lambda p: shift(tongue_w, (0, -0.004, 0.035)),
    }


def arkit_deltas(rig: Rig) -> Float:
    """``(52, V, 3)`` position deltas in :data:`ARKIT_BLENDSHAPES` order; eyeballs stay fixed."""
    fields = _left_fields(rig)
    skin = (rig.part <= PART_BAG)[:, None]
    mirrored = rig.positions * MIRROR
    out = np.zeros((len(ARKIT_BLENDSHAPES), *rig.positions.shape))
    for m, name in enumerate(ARKIT_BLENDSHAPES):
        if name in fields:
            out[m] = fields[name](rig.positions) * skin
        else:  # a right target: the mirror image of the left one
            out[m] = fields[mirror_name(name)](mirrored) * MIRROR * skin
    return out
