"""Time filters of the three-point solver: a causal low-pass with restarts, a rotation blend
that stays continuous in time, and fractional rotations.

Used by :mod:`armatura.vr.solver`; every function works on all frames at once.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from armatura._checks import Float
from armatura.math import quat

__all__ = ["blend_rotations", "power", "smooth"]


def power(q: Float, fraction: Float | float) -> Float:
    """``q ** fraction``: the same axis, ``fraction`` of the (short-arc) angle."""
    c = quat.canonical(q)
    return quat.from_rotvec(quat.as_rotvec(c) * np.asarray(fraction)[..., None])


def smooth(times: Float, values: Float, time_constant: float, reset_gap: float) -> Float:
    """Causal first-order low-pass of ``values (T, ...)`` (``y += a (x - y)``, ``a`` from the
    median frame step and ``time_constant``); restarts after a gap longer than ``reset_gap``
    (so several avatars can be concatenated on the time axis with gaps between them).

    One ``scipy.signal.lfilter`` over all frames; each restart subtracts the decaying carry-over
    from the previous segment (the filter is linear), so nothing loops over frames.
    """
    count = values.shape[0]
    if count < 2 or time_constant <= 0.0:
        return values.copy()
    step = np.diff(times)
    dt = float(np.median(step))
    alpha = 1.0 - np.exp(-dt / time_constant)
    start = np.zeros(count, dtype=bool)
    start[0] = True
    start[1:] = step > reset_gap
    first = np.flatnonzero(start)
    segment = np.cumsum(start) - 1
    base = values[first][segment]
    x = values - base
    y = lfilter([alpha], [1.0, alpha - 1.0], x, axis=0)
    index = np.arange(count)
    seg_start = first[segment]
    carry = np.where(seg_start > 0, seg_start - 1, 0)
    decay = (1.0 - alpha) ** (index - seg_start + 1)
    shape = (count,) + (1,) * (values.ndim - 1)
    leak = np.where((seg_start > 0).reshape(shape), decay.reshape(shape) * y[carry], 0.0)
    return y - leak + base


def _sign_continuous(q: Float) -> Float:
    """``q (T, 4)`` with signs flipped so that consecutive quaternions have ``dot >= 0``."""
    flip = np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0.0, -1.0, 1.0)
    return q * np.concatenate([[1.0], np.cumprod(flip)])[:, None]


def blend_rotations(a: Float, b: Float, weight: Float) -> Float:
    """``normalize((1 - w) a + w b)`` over frames ``(T, 4)``, continuous in time even when
    ``a`` and ``b`` drift more than a half turn apart during a blend (where a per-frame
    short-arc slerp would jump to the other arc): both sequences are made sign-continuous and
    each blend keeps the relative sign it started with."""
    a, b = _sign_continuous(a), _sign_continuous(b)
    # each blend (a run of 0 < w < 1) starts on the short arc and keeps its sign; where
    # w is 0 or 1 the other sign is irrelevant, so switching there is seamless
    settled = (weight <= 0.0) | (weight >= 1.0)
    anchor = np.maximum.accumulate(np.where(settled, np.arange(weight.shape[0]), 0))
    b = b * np.where(np.sum(a[anchor] * b[anchor], axis=-1) < 0.0, -1.0, 1.0)[:, None]
    mix = (1.0 - weight)[:, None] * a + weight[:, None] * b
    norm = np.linalg.norm(mix, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, mix / np.maximum(norm, 1e-12), b)
