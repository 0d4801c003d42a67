"""Gait features of a walk, to say how much of a person's gait a retarget keeps.

:func:`gait_features` measures, from model-space joint positions alone (so a source and its
retarget are measured the same way, each on its own skeleton):

- ``cadence`` (steps/min): two steps per stride over the median stride time, the time
  between consecutive strikes of one foot; a strike is the start of a foot's contact
  (:func:`armatura.capture.contacts.find_contacts` of the foot and toes roles, under
  :data:`STRIKE_HEIGHT` and :data:`STRIKE_SPEED`). Medians, so a dragged foot's extra
  strike moves the figure little;
- ``stride`` (per leg length): the median horizontal distance between consecutive strikes
  of one foot, over :func:`armatura.capture.retarget.leg_length`;
- ``arm_swing`` (degrees): the interquartile range of each upper arm's angle in the
  sagittal plane (forward of the hips' heading, up), the mean of both arms;
  (arm swing and lean are measured from the first strike to the last);
- ``trunk_lean`` (degrees): the mean forward angle of the trunk (hips to neck, else head) from
  the vertical in that plane.

The heading at each frame is up x (left upper leg - right upper leg), horizontal. A walk with
fewer than two strikes of a foot has no stride (NaN), fewer than two strikes no cadence.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, finite
from armatura.capture.contacts import contact_intervals, find_contacts
from armatura.capture.retarget import leg_length
from armatura.errors import ValidationError
from armatura.skeleton.bone_map import BoneMap

__all__ = ["STRIKE_HEIGHT", "STRIKE_SPEED", "GaitFeatures", "foot_strikes", "gait_features", "kept"]

_UP = np.array([0.0, 1.0, 0.0])
STRIKE_HEIGHT = 0.05
"""Height (m) above its lowest under which a foot may have struck."""
STRIKE_SPEED = 0.3
"""Horizontal speed (m/s) under which a low foot has struck."""


@dataclass(frozen=True, slots=True)
class GaitFeatures:
    """Cadence (steps/min), stride per leg length, arm swing and trunk lean (degrees)."""

    cadence: float
    stride: float
    arm_swing: float
    trunk_lean: float


def _heading(bones: BoneMap, p: Float) -> Float:
    left = p[:, bones["leftUpperLeg"]] - p[:, bones["rightUpperLeg"]]
    forward = np.cross(left, _UP)
    forward[:, 1] = 0.0
    return forward / np.maximum(np.linalg.norm(forward, axis=-1, keepdims=True), 1e-12)


def _sagittal(v: Float, forward: Float) -> Float:
    """Angle (degrees) of ``v (T, 3)`` from straight up towards ``forward``, in the plane
    (forward, up)."""
    return np.degrees(np.arctan2(np.sum(v * forward, axis=-1), v[:, 1]))


def foot_strikes(
    bones: BoneMap, positions: ArrayLike, times: ArrayLike
) -> dict[str, NDArray[np.intp]]:
    """The frames of each foot's strikes (``"left"``, ``"right"`` -> indices) in joint
    positions ``(T, J, 3)`` at ``times (T,)`` (module docstring)."""
    p = finite(positions, "positions", (3,))
    out: dict[str, NDArray[np.intp]] = {}
    for side in ("left", "right"):
        roles = [side + "Foot"] + ([side + "Toes"] if side + "Toes" in bones.roles else [])
        joints = [bones[r] for r in roles]
        mask = find_contacts(p[:, joints], times, height=STRIKE_HEIGHT, speed=STRIKE_SPEED)
        out[side] = contact_intervals(mask.any(axis=-1))[:, 0]
    return out


def gait_features(
    bones: BoneMap,
    positions: ArrayLike,
    times: ArrayLike,
    *,
    strikes: Mapping[str, ArrayLike] | None = None,
) -> GaitFeatures:
    """The features of joint positions ``(T, J, 3)`` (model space, m, +Y up) of
    ``bones.skeleton`` at ``times (T,)`` (module docstring). ``strikes`` gives the strike
    frames (:func:`foot_strikes`, e.g. the source's, to measure a retarget at the same
    events); by default they are found in ``positions``."""
    p = finite(positions, "positions", (3,))
    t = finite(times, "times")
    if p.ndim != 3 or p.shape[1] != len(bones.skeleton) or t.shape != p.shape[:1]:
        raise ValidationError(
            f"positions: expected shape (T, {len(bones.skeleton)}, 3) with times (T,), got "
            f"{p.shape} and {t.shape}"
        )
    forward = _heading(bones, p)
    found = foot_strikes(bones, p, t) if strikes is None else strikes
    times_of: list[float] = []
    periods: list[float] = []
    strides: list[float] = []
    for side in ("left", "right"):
        starts = np.asarray(found.get(side, ()), dtype=np.intp)
        if starts.size and (starts.min() < 0 or starts.max() >= t.size):
            raise ValidationError(f"strikes[{side!r}]: expected frame indices in 0..{t.size - 1}")
        times_of += list(t[starts])
        periods += list(np.diff(t[starts]))
        where = p[starts, bones[side + "Foot"]][:, [0, 2]]
        strides += list(np.linalg.norm(np.diff(where, axis=0), axis=-1))
    strikes_sorted = sorted(times_of)
    cadence = 120.0 / float(np.median(periods)) if periods else float("nan")
    stride = float(np.median(strides)) / leg_length(bones) if strides else float("nan")
    if len(strikes_sorted) >= 2:  # the walk: from the first strike to the last
        inside = (t >= strikes_sorted[0]) & (t <= strikes_sorted[-1])
        p, forward = p[inside], forward[inside]
    swings = []
    for side in ("left", "right"):
        arm = p[:, bones[side + "LowerArm"]] - p[:, bones[side + "UpperArm"]]
        angle = _sagittal(-arm, -forward)  # 0 hanging down, positive swung forward
        swings.append(float(np.subtract(*np.percentile(angle, [75, 25]))))
    top = bones.get("neck")
    trunk = p[:, bones["head"] if top is None else top] - p[:, bones["hips"]]
    lean = float(np.mean(_sagittal(trunk, forward)))
    return GaitFeatures(cadence, stride, float(np.mean(swings)), lean)


def kept(source: GaitFeatures, target: GaitFeatures) -> dict[str, float]:
    """How much of each feature the target keeps: the ratio target / source for cadence,
    stride and arm swing, and for the trunk lean the difference target - source (degrees)."""
    return {
        "cadence": target.cadence / source.cadence,
        "stride": target.stride / source.stride,
        "arm_swing": target.arm_swing / source.arm_swing,
        "trunk_lean_difference": target.trunk_lean - source.trunk_lean,
    }
