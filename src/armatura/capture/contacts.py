"""Contacts: when a foot, a toe or a hand of a capture rests on the ground.

:func:`find_contacts` marks a joint in contact at a sample when it is both low and slow: its
height above the ground under ``height`` (m) and its horizontal speed under ``speed`` (m/s).
The ground is each joint's lowest height over the clip (``ground="lowest"``, the rule
:mod:`armatura.motion.skating` uses for captures, whose floor is rarely at ``y = 0``) or a
given height. The speed at a sample is the horizontal distance to the next sample over the
time step (the last sample repeats the one before). Then gaps shorter than ``min_duration``
seconds are filled (a heel that flickers up for one frame) and contacts shorter than it are
dropped (a swing foot passing low and slow), in that order.

:func:`contact_intervals` turns one joint's mask into ``(start, end)`` sample index pairs
(``end`` inclusive), what :mod:`armatura.capture.plant` pins.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, finite, positive
from armatura.errors import ValidationError

__all__ = ["CONTACT_HEIGHT", "CONTACT_SPEED", "MIN_DURATION", "contact_intervals", "find_contacts"]

CONTACT_HEIGHT = 0.08
"""Default height (m) above the ground under which a joint may be in contact."""
CONTACT_SPEED = 0.8
"""Default horizontal speed (m/s) under which a low joint is in contact."""
MIN_DURATION = 0.1
"""Default shortest contact and shortest gap between contacts (s)."""


def contact_intervals(mask: ArrayLike) -> NDArray[np.intp]:
    """``(N, 2)`` sample indices ``(start, end)`` (``end`` inclusive) of the runs of True in
    a 1-D boolean ``mask``."""
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 1:
        raise ValidationError(f"mask: expected a 1-D boolean array, got shape {m.shape}")
    step = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    return np.stack([np.flatnonzero(step == 1), np.flatnonzero(step == -1) - 1], axis=-1)


def _clean(mask: NDArray[np.bool_], times: Float, min_duration: float) -> NDArray[np.bool_]:
    """Fill short gaps, then drop short contacts, of one joint's mask."""
    out = mask.copy()
    gaps = contact_intervals(~out)
    inner = (gaps[:, 0] > 0) & (gaps[:, 1] < out.size - 1)  # gaps between two contacts
    short = times[np.minimum(gaps[:, 1] + 1, out.size - 1)] - times[np.maximum(gaps[:, 0] - 1, 0)]
    for a, b in gaps[inner & (short < min_duration + 1e-9)]:
        out[a : b + 1] = True
    runs = contact_intervals(out)
    for a, b in runs[times[runs[:, 1]] - times[runs[:, 0]] < min_duration - 1e-9]:
        out[a : b + 1] = False
    return out


def find_contacts(
    positions: ArrayLike,
    times: ArrayLike,
    *,
    height: float = CONTACT_HEIGHT,
    speed: float = CONTACT_SPEED,
    ground: float | Literal["lowest"] = "lowest",
    min_duration: float = MIN_DURATION,
) -> NDArray[np.bool_]:
    """Contacts ``(T, K)`` of joint tracks ``positions (T, K, 3)`` (model space, +Y up, m) at
    increasing ``times (T,)`` (module docstring)."""
    p = finite(positions, "positions", (3,))
    if p.ndim != 3 or p.shape[0] < 2:
        raise ValidationError(f"positions: expected shape (T >= 2, K, 3), got {p.shape}")
    t = finite(times, "times")
    if t.shape != p.shape[:1]:
        raise ValidationError(f"times: expected shape ({p.shape[0]},), got {t.shape}")
    if np.any(np.diff(t) <= 0.0):
        raise ValidationError("times: expected strictly increasing times, got a step <= 0")
    h_max = positive(height, "height")
    v_max = positive(speed, "speed")
    shortest = positive(min_duration, "min_duration", zero=True)
    if isinstance(ground, str):
        if ground != "lowest":
            raise ValidationError(f"ground: expected a height or 'lowest', got {ground!r}")
        floor = p[..., 1].min(axis=0)
    else:
        floor = np.full(p.shape[1], float(finite(ground, "ground")))
    step = np.diff(p, axis=0)
    v = np.hypot(step[..., 0], step[..., 2]) / np.diff(t)[:, None]
    v = np.concatenate([v, v[-1:]], axis=0)
    raw = (p[..., 1] - floor < h_max) & (v < v_max)
    return np.stack([_clean(raw[:, k], t, shortest) for k in range(p.shape[1])], axis=-1)
