"""A C1 quaternion spline through rotation keys: the cumulative cubic Bezier form.

Between keys ``k`` and ``k + 1`` (duration ``d``) the rotation is

    q(s) = q_k exp(w1 b1(s)) exp(w2 b2(s)) exp(w3 b3(s)),  s in [0, 1]

with the cumulative Bernstein basis ``b1 = 1 - (1 - s)^3``, ``b2 = 3 s^2 - 2 s^3``,
``b3 = s^3`` and rotation vectors ``w1 = v_k d / 3``, ``w3 = v_{k+1} d / 3``,
``w2 = log(exp(w1)^-1 q_k^-1 q_{k+1} exp(w3)^-1)`` (Kim, Kim and Shin 1995). It passes through
every key, and its body-frame angular velocity at key ``k`` is ``v_k`` from both sides, so it
is C1 for any key spacing. ``v_k`` is the Catmull-Rom estimate: the spacing-weighted mean of the
two neighbouring segments' angular velocities (one-sided at the ends).
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float
from armatura.math import quat

__all__ = ["angular_velocities", "control_rotvecs", "evaluate_rotation_spline"]


def _segment_rotvecs(q: Float) -> Float:
    """Body-frame rotation vector of each segment ``q_k^-1 q_{k+1}`` (short arc)."""
    return quat.as_rotvec(quat.multiply(quat.conjugate(q[:-1]), q[1:]))


def angular_velocities(times: Float, q: Float) -> Float:
    """Body-frame angular velocity ``v_k (K, 3)`` at every key (rad/s)."""
    k = times.size
    if k < 2:
        return np.zeros((k, 3))
    d = np.diff(times)[:, None]
    seg = _segment_rotvecs(q) / d  # (K-1, 3): mean velocity of each segment
    v = np.empty((k, 3))
    v[0], v[-1] = seg[0], seg[-1]
    # weighted so the estimate is exact for a constant angular velocity about a fixed axis
    d0, d1 = d[:-1], d[1:]
    v[1:-1] = (seg[:-1] * d1 + seg[1:] * d0) / (d0 + d1)
    return v


def control_rotvecs(times: Float, q: Float) -> tuple[Float, Float, Float]:
    """``(w1, w2, w3)``, each ``(K-1, 3)``: the cumulative-form rotation vectors per segment."""
    v = angular_velocities(times, q)
    d = np.diff(times)[:, None]
    w1 = v[:-1] * d / 3.0
    w3 = v[1:] * d / 3.0
    q1 = quat.multiply(q[:-1], quat.from_rotvec(w1))
    q2 = quat.multiply(q[1:], quat.from_rotvec(-w3))
    w2 = quat.as_rotvec(quat.multiply(quat.conjugate(q1), q2))
    return w1, w2, w3


def evaluate_rotation_spline(
    times: Float, q: Float, k: np.ndarray, alpha: Float, controls: tuple[Float, Float, Float]
) -> Float:
    """Rotations at segment ``k`` and fraction ``alpha`` (both shaped like the query times)."""
    w1, w2, w3 = controls
    s = alpha[..., None]
    b1 = 1.0 - (1.0 - s) ** 3
    b2 = s * s * (3.0 - 2.0 * s)
    b3 = s**3
    out = quat.multiply(q[k], quat.from_rotvec(w1[k] * b1))
    out = quat.multiply(out, quat.from_rotvec(w2[k] * b2))
    return quat.multiply(out, quat.from_rotvec(w3[k] * b3))
