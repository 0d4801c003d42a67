"""Gait features of a walk, to say how much of a person's gait a retarget keeps.

:func:`gait_features` measures, from model-space joint positions alone (so a source and its
retarget are measured the same way, each on its own skeleton):

- ``cadence`` (steps/min): foot strikes, the starts of each foot's contacts
  (:func:`armatura.capture.contacts.find_contacts` of the foot and toes roles), over the time
  from the first strike to the last;
- ``stride`` (per leg length): the mean horizontal distance between consecutive strikes of
  one foot, over :func:`armatura.capture.retarget.leg_length`;
- ``arm_swing`` (degrees): the interquartile range of each upper arm's angle in the
  sagittal plane (forward of the hips' heading, up), the mean of both arms;
  (arm swing and lean are measured from the first strike to the last);
- ``trunk_lean`` (degrees): the mean forward angle of the trunk (hips to neck, else head) from
  the vertical in that plane.

The heading at each frame is up x (left upper leg - right upper leg), horizontal. A walk with
fewer than two strikes of a foot has no stride (NaN), fewer than two strikes no cadence.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, finite
from armatura.capture.contacts import contact_intervals, find_contacts
from armatura.capture.retarget import leg_length
from armatura.errors import ValidationError
from armatura.skeleton.bone_map import BoneMap

__all__ = ["GaitFeatures", "gait_features", "kept"]

_UP = np.array([0.0, 1.0, 0.0])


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


def gait_features(bones: BoneMap, positions: ArrayLike, times: ArrayLike) -> GaitFeatures:
    """The features of joint positions ``(T, J, 3)`` (model space, m, +Y up) of
    ``bones.skeleton`` at ``times (T,)`` (module docstring)."""
    p = finite(positions, "positions", (3,))
    t = finite(times, "times")
    if p.ndim != 3 or p.shape[1] != len(bones.skeleton) or t.shape != p.shape[:1]:
        raise ValidationError(
            f"positions: expected shape (T, {len(bones.skeleton)}, 3) with times (T,), got "
            f"{p.shape} and {t.shape}"
        )
    forward = _heading(bones, p)
    strikes: list[float] = []
    strides: list[float] = []
    for side in ("left", "right"):
        roles = [side + "Foot"] + ([side + "Toes"] if side + "Toes" in bones.roles else [])
        joints = [bones[r] for r in roles]
        mask = find_contacts(p[:, joints], t).any(axis=-1)
        starts = contact_intervals(mask)[:, 0]
        strikes += list(t[starts])
        where = p[starts, bones[side + "Foot"]][:, [0, 2]]
        strides += list(np.linalg.norm(np.diff(where, axis=0), axis=-1))
    strikes.sort()
    span = strikes[-1] - strikes[0] if len(strikes) >= 2 else 0.0
    cadence = 60.0 * (len(strikes) - 1) / span if span > 0 else float("nan")
    stride = float(np.mean(strides)) / leg_length(bones) if strides else float("nan")
    if len(strikes) >= 2:  # the walk: from the first strike to the last
        inside = (t >= strikes[0]) & (t <= strikes[-1])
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
