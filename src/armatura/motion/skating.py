"""Foot skating: how fast the toes slide while they are on (or near) the ground.

The measure of the motion-synthesis papers: each toe's horizontal speed, weighted by
``clamp(2 - 2^(h / H), 0, 1)`` where ``h`` is its height above the ground and ``H`` the height
threshold (2.5 cm): full weight on the ground, none at ``h >= H``. It is evaluated on the motion
resampled at 30 Hz and averaged over the intervals between samples and over the feet.

Per interval ``[t_i, t_i+1]``: the speed is ``|(dx, dz)| / dt`` (the horizontal displacement over
the interval) and ``h`` the mean of the two samples' heights minus the ground. The result is in
**m/s** (multiply by 100 for the cm/s the papers print). The ground is ``y = 0`` for generated
motion; for a capture, whose floor is rarely at zero, ``ground="lowest"`` takes each foot's
lowest toe height over the clip (the rule ``docs/gait.md`` uses for the CMU walk). See
``docs/gait.md`` for the figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, finite, positive
from armatura.anim import Clip, sample
from armatura.errors import ValidationError
from armatura.skeleton import Skeleton, local_to_model

__all__ = ["HEIGHT_THRESHOLD", "RATE", "clip_foot_skating", "foot_skating", "toe_joints"]

HEIGHT_THRESHOLD = 0.025
"""``H`` (m): toes at or above this height over the ground carry no weight."""
RATE = 30.0
"""The sampling rate (Hz) the measure is defined at."""

Ground = float | ArrayLike | Literal["lowest"]


def _resample(positions: Float, times: Float, rate: float) -> tuple[Float, Float]:
    """``positions (T, F, 3)`` linearly interpolated at ``times[0] + k / rate``."""
    count = int(np.floor((times[-1] - times[0]) * rate + 1e-9)) + 1
    grid = times[0] + np.arange(count) / rate
    i = np.clip(np.searchsorted(times, grid, side="right") - 1, 0, times.size - 2)
    w = ((grid - times[i]) / (times[i + 1] - times[i]))[:, None, None]
    return (1.0 - w) * positions[i] + w * positions[i + 1], grid


def foot_skating(
    positions: ArrayLike,
    times: ArrayLike,
    *,
    height_threshold: float = HEIGHT_THRESHOLD,
    rate: float | None = RATE,
    ground: Ground = 0.0,
) -> float:
    """The foot-skating measure (m/s) of toe tracks ``positions (T, F, 3)`` (model space, +Y
    up) at increasing ``times (T,)``.

    ``rate`` (Hz) resamples the tracks linearly on ``times[0] + k / rate`` first (``None``:
    use the samples as given; tracks already at ``rate`` are unchanged). ``ground``: the
    floor's height, one number or one per foot ``(F,)``, or ``"lowest"`` (each foot's lowest
    height over the tracks). Returns the mean over intervals and feet of the horizontal speed
    times ``clamp(2 - 2^(h / height_threshold), 0, 1)``.
    """
    p = finite(positions, "positions", (3,))
    if p.ndim != 3 or p.shape[0] < 2:
        raise ValidationError(f"positions: expected shape (T >= 2, F, 3), got {p.shape}")
    t = finite(times, "times")
    if t.shape != p.shape[:1]:
        raise ValidationError(f"times: expected shape ({p.shape[0]},), got {t.shape}")
    if np.any(np.diff(t) <= 0.0):
        raise ValidationError("times: expected strictly increasing times, got a step <= 0")
    threshold = positive(height_threshold, "height_threshold")
    if isinstance(ground, str):
        if ground != "lowest":
            raise ValidationError(f"ground: expected a height or 'lowest', got {ground!r}")
        floor = p[..., 1].min(axis=0)
    else:
        floor = finite(ground, "ground")
        if floor.shape not in ((), (p.shape[1],)):
            raise ValidationError(
                f"ground: expected a number or shape ({p.shape[1]},), got {floor.shape}"
            )
    if rate is not None:
        p, t = _resample(p, t, positive(rate, "rate"))
        if t.size < 2:
            raise ValidationError(f"times: expected at least two samples at {rate} Hz")
    step = np.diff(p, axis=0)
    speed = np.hypot(step[..., 0], step[..., 2]) / np.diff(t)[:, None]
    height = 0.5 * (p[1:, :, 1] + p[:-1, :, 1]) - floor
    weight = np.clip(2.0 - np.exp2(height / threshold), 0.0, 1.0)
    return float(np.mean(speed * weight))


def toe_joints(skeleton: Skeleton) -> list[int]:
    """The joints whose name contains ``toe`` (any case) and whose parent's does not: one per
    foot on the usual skeletons (``LeftToes``, CMU's ``LeftToe``); not ``LeftToe_End``."""
    names = [n.lower() for n in skeleton.names]
    return [
        j
        for j, n in enumerate(names)
        if "toe" in n and not (skeleton.parents[j] >= 0 and "toe" in names[skeleton.parents[j]])
    ]


def clip_foot_skating(
    skeleton: Skeleton,
    clip: Clip,
    toes: Sequence[int | str] | None = None,
    *,
    height_threshold: float = HEIGHT_THRESHOLD,
    rate: float = RATE,
    ground: Ground = 0.0,
) -> float:
    """:func:`foot_skating` (m/s) of ``clip`` on ``skeleton``, sampled at ``rate`` Hz from its
    start to its end, the toe positions from forward kinematics. ``toes``: the toe joints
    (default :func:`toe_joints`)."""
    joints = toe_joints(skeleton) if toes is None else [skeleton.resolve(j) for j in toes]
    if not joints:
        raise ValidationError("toes: expected toe joints, got none named like 'toe'; pass toes=")
    r = positive(rate, "rate")
    if clip.end - clip.start < 1.0 / r - 1e-9:
        raise ValidationError(f"clip: expected at least two samples at {r} Hz, got one")
    t = clip.start + np.arange(int(np.floor((clip.end - clip.start) * r + 1e-9)) + 1) / r
    p = local_to_model(skeleton, sample(clip, skeleton, t))[:, joints][..., :3, 3]
    return foot_skating(p, t, height_threshold=height_threshold, rate=None, ground=ground)
