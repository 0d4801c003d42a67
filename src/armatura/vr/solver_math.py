"""Quaternion kernels of the three-point solver, lean for tiny batches.

:class:`armatura.vr.live.LiveAvatar` calls the solver's stages on one avatar (or a handful) per
frame, where NumPy's per-call overhead, not arithmetic, is the cost. The products here are
those of :mod:`armatura.math.quat` (same terms, same order of summation, so the same bits),
written as a gather of all term pairs and one sum instead of a dozen slices, and without the
argument checks (the solver's arrays are checked at its boundary). The other functions are
:mod:`armatura.math.quat`'s, re-exported so the solver imports one module.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float
from armatura.math import quat as _quat
from armatura.math.quat import (
    as_rotvec,
    canonical,
    from_rotvec,
    from_two_vectors,
    identity,
    swing_twist,
)

__all__ = [
    "as_rotvec",
    "canonical",
    "conjugate",
    "cross",
    "from_axis_angle",
    "from_matrix",
    "from_rotvec",
    "from_two_vectors",
    "identity",
    "multiply",
    "rotate",
    "swing_twist",
]

# Hamilton product: out[i] = sum_n sign[i, n] a[left[i, n]] b[right[i, n]], in quat.multiply's order
_LEFT = np.array([[3, 0, 1, 2], [3, 0, 1, 2], [3, 0, 1, 2], [3, 0, 1, 2]])
_RIGHT = np.array([[0, 3, 2, 1], [1, 2, 3, 0], [2, 1, 0, 3], [3, 0, 1, 2]])
_SIGN = np.array([[1.0, 1.0, 1.0, -1.0], [1.0, -1.0, 1.0, 1.0], [1.0, 1.0, -1.0, 1.0],
                  [1.0, -1.0, -1.0, -1.0]])  # fmt: skip
_CONJ = np.array([-1.0, -1.0, -1.0, 1.0])
_CROSS_A = np.array([1, 2, 0, 2, 0, 1])  # (a_y, a_z, a_x) then (a_z, a_x, a_y)
_CROSS_B = np.array([2, 0, 1, 1, 2, 0])


def multiply(a: Float, b: Float) -> Float:
    """``a * b`` over broadcast batches ``(..., 4)`` (:func:`armatura.math.quat.multiply`)."""
    return np.asarray((a[..., _LEFT] * b[..., _RIGHT] * _SIGN).sum(axis=-1))


def from_matrix(m: Float) -> Float:
    """:func:`armatura.math.quat.from_matrix` (Shepperd's method, ``w >= 0``; the same terms,
    so the same bits) for a batch ``(N, 3, 3)``; where every matrix takes the same case (its
    largest of the diagonal and the trace, as a frame of one avatar always does) that case
    alone, without the boolean gathers of the general one."""
    m00, m11, m22 = m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]
    trace = m00 + m11 + m22
    case = np.argmax(np.stack([m00, m11, m22, trace], axis=-1), axis=-1)
    c = int(case[0])
    if not np.all(case == c):
        return _quat.from_matrix(m)
    if c == 3:
        r = np.sqrt(1.0 + m00 + m11 + m22) * 2.0
        q = np.stack([(m[:, 2, 1] - m[:, 1, 2]) / r, (m[:, 0, 2] - m[:, 2, 0]) / r,
                      (m[:, 1, 0] - m[:, 0, 1]) / r, 0.25 * r], axis=-1)  # fmt: skip
    else:
        i, j, k = c, (c + 1) % 3, (c + 2) % 3
        r = np.sqrt(1.0 + m[:, i, i] - m[:, j, j] - m[:, k, k]) * 2.0
        q = np.empty((m.shape[0], 4))
        q[:, i] = 0.25 * r
        q[:, j] = (m[:, j, i] + m[:, i, j]) / r
        q[:, k] = (m[:, k, i] + m[:, i, k]) / r
        q[:, 3] = (m[:, k, j] - m[:, j, k]) / r
    q = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    return canonical(q)


def conjugate(q: Float) -> Float:
    """``(-x, -y, -z, w)``."""
    return np.asarray(q * _CONJ)


def cross(a: Float, b: Float) -> Float:
    """``a x b`` over ``(..., 3)``: both products in one gather each."""
    p = a[..., _CROSS_A] * b[..., _CROSS_B]
    return np.asarray(p[..., :3] - p[..., 3:])


def rotate(q: Float, v: Float) -> Float:
    """Vectors ``v (..., 3)`` rotated by unit ``q (..., 4)`` (:func:`armatura.math.quat.rotate`:
    ``t = 2 u x v``, ``v + w t + u x t``)."""
    u = q[..., :3]
    t = 2.0 * cross(u, v)
    return np.asarray((v + q[..., 3:] * t) + cross(u, t))


def from_axis_angle(axis: Float, angle: Float | float) -> Float:
    """Rotation of ``angle`` about ``axis (..., 3)`` (normalized here; non-zero, not checked),
    broadcast (:func:`armatura.math.quat.from_axis_angle`)."""
    half = 0.5 * np.asarray(angle, dtype=np.float64)
    xyz = axis / np.sqrt((axis * axis).sum(axis=-1))[..., None] * np.sin(half)[..., None]
    w = np.broadcast_to(np.cos(half)[..., None], (*xyz.shape[:-1], 1))
    return np.concatenate([xyz, w], axis=-1)
