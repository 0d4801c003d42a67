"""Euler angles <-> unit quaternions, for all 12 axis orders, intrinsic or extrinsic.

Conventions (see ``docs/conventions.md``): quaternions are ``(..., 4)`` scalar last
``(x, y, z, w)``, Hamilton, active; angles are ``(..., 3)`` radians, float64; every function
broadcasts over the leading axes.

``order`` is three letters of ``x``, ``y``, ``z`` (case does not matter) with no two neighbours
equal: the six Tait-Bryan orders ``xyz xzy yxz yzx zxy zyx`` and the six proper Euler orders
``xyx xzx yxy yzy zxz zyz``.

- Intrinsic (the default): rotations about the moving axes, in the given order, so ``"zyx"``
  with angles ``(a, b, c)`` is ``q = q_z(a) * q_y(b) * q_x(c)`` (matrix ``Rz @ Ry @ Rx``). This is
  what BVH channels ``Zrotation Yrotation Xrotation`` mean, and scipy's upper-case ``"ZYX"``.
- Extrinsic (``extrinsic=True``): rotations about the fixed axes, applied in the given order, so
  ``"zyx"`` is ``q = q_x(c) * q_y(b) * q_z(a)``; scipy's lower-case ``"zyx"``.

:func:`as_euler` returns the first and third angles in ``(-pi, pi]`` and the middle one in
``[-pi/2, pi/2]`` (Tait-Bryan) or ``[0, pi]`` (proper Euler), the ranges scipy uses. At gimbal
lock (middle angle at an end of its range) only the sum or difference of the outer angles is
defined; there the third angle is set to zero, as scipy does. ``from_euler(as_euler(q))``
reproduces ``q`` up to sign in every case.

The decomposition is the quaternion method of Bernardes and Viollet, "Quaternion to Euler angles
conversion: A direct, general and computationally efficient method", PLoS ONE 17(11), 2022:
a Tait-Bryan order is turned into a proper Euler one by a fixed quarter turn about the middle
axis, and the angles then come from two ``atan2`` of quaternion components. It needs no unit
norm and no matrix.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, as_quat
from armatura.errors import ValidationError
from armatura.math.quat import canonical

__all__ = ["as_euler", "from_euler"]

_AXES = {"x": 0, "y": 1, "z": 2}
_TWO_PI = 2.0 * np.pi
# tan(middle / 2) below this counts as gimbal lock; zeroing the third angle then moves the
# quaternion by at most 2 * _LOCK, well inside the round-trip tolerance.
_LOCK = 1e-14


def _parse_order(order: object) -> tuple[int, int, int]:
    """Axis indices of ``order``; ValidationError unless it is one of the 12 valid orders."""
    if isinstance(order, str) and len(order) == 3 and set(order.lower()) <= set(_AXES):
        a, b, c = (_AXES[ch] for ch in order.lower())
        if a != b and b != c:
            return a, b, c
    raise ValidationError(
        f"order: expected 3 letters of x, y, z with no two neighbours equal, got {order!r}"
    )


def _extrinsic_axes(order: object, extrinsic: bool) -> tuple[int, int, int]:
    """``(i, j, k)``: the axes in the order the rotations apply (first ``i``, last ``k``).

    An intrinsic sequence equals the extrinsic one with the axes (and angles) reversed.
    """
    a, b, c = _parse_order(order)
    return (a, b, c) if extrinsic else (c, b, a)


def _parity(i: int, j: int, k: int) -> float:
    """+1 if ``(i, j, k)`` is a cyclic permutation of ``(0, 1, 2)``, else -1."""
    return 1.0 if (j - i) % 3 == 1 and (k - j) % 3 == 1 else -1.0


def from_euler(angles: ArrayLike, order: str, *, extrinsic: bool = False) -> Float:
    """Euler angles ``(..., 3)`` (radians) to unit quaternions ``(..., 4)``.

    ``angles[..., n]`` is the angle about the ``n``-th letter of ``order``. Intrinsic by
    default (``q = q_a(angles[0]) * q_b(angles[1]) * q_c(angles[2])`` for ``order == "abc"``);
    ``extrinsic=True`` gives ``q = q_c(angles[2]) * q_b(angles[1]) * q_a(angles[0])``.
    Of ``q`` and ``-q`` (the same rotation) the result is the one with ``w >= 0``.
    """
    i, j, k = _extrinsic_axes(order, extrinsic)
    angles = as_float(angles, "angles", (3,))
    # t1 is applied first, t3 last, about the fixed axes i, j, k
    half = 0.5 * angles
    if extrinsic:
        h1, h2, h3 = half[..., 0], half[..., 1], half[..., 2]
    else:
        h1, h2, h3 = half[..., 2], half[..., 1], half[..., 0]
    out = np.empty((*angles.shape[:-1], 4))
    if i == k:
        # q_i(t3) q_j(t2) q_i(t1) = c2 (cos s + sin s e_i) + s2 (cos d e_j + sin d e_i e_j)
        # with s = (t1 + t3) / 2, d = (t3 - t1) / 2 and e_i e_j = eps e_m
        m = 3 - i - j
        eps = _parity(i, j, m)
        s = h1 + h3
        d = h3 - h1
        c2 = np.cos(h2)
        s2 = np.sin(h2)
        out[..., 3] = c2 * np.cos(s)
        out[..., i] = c2 * np.sin(s)
        out[..., j] = s2 * np.cos(d)
        out[..., m] = (eps * s2) * np.sin(d)
        return canonical(out)
    eps = _parity(i, j, k)
    c1, s1 = np.cos(h1), np.sin(h1)
    c2, s2 = np.cos(h2), np.sin(h2)
    c3, s3 = np.cos(h3), np.sin(h3)
    c1c2 = c1 * c2
    s1s2 = s1 * s2
    c1s2 = c1 * s2
    s1c2 = s1 * c2
    es3 = s3 if eps > 0 else -s3  # eps * s3
    out[..., 3] = c1c2 * c3 + s1s2 * es3
    out[..., i] = s1c2 * c3 - c1s2 * es3
    out[..., j] = c1s2 * c3 + s1c2 * es3
    qk = c1c2 * es3 - s1s2 * c3  # eps * q_k
    out[..., k] = qk if eps > 0 else -qk
    return canonical(out)


def _wrap_in_place(a: Float) -> Float:
    """Angles in [-2 pi, 2 pi] wrapped to (-pi, pi], overwriting ``a`` (a fresh temporary)."""
    a -= _TWO_PI * (a > np.pi)  # faster than nested np.where
    a += _TWO_PI * (a <= -np.pi)
    return a


def as_euler(q: ArrayLike, order: str, *, extrinsic: bool = False) -> Float:
    """Quaternions ``(..., 4)`` (any non-zero norm) to Euler angles ``(..., 3)`` in radians.

    The inverse of :func:`from_euler` with the same ``order`` and ``extrinsic``; see the module
    docstring for the angle ranges and what happens at gimbal lock.
    """
    i, j, k = _extrinsic_axes(order, extrinsic)
    q = as_quat(q)
    w = q[..., 3]
    proper = i == k
    if proper:
        k = 3 - i - j
    eps = _parity(i, j, k)
    # components (a, b, c, d) of q (proper) or of sqrt(2) q_j(pi/2) * q (Tait-Bryan, where the
    # quarter turn maps the sequence i, j, k to i, j, i) on the basis (1, e_i, e_j, e_m) with
    # e_m = eps e_k = e_i e_j. Both are a proper sequence i, j, i with middle angle t2:
    #   a + b e_i = cos(t2/2) exp(e_i (t1 + t3)/2)
    #   c + d e_i = sin(t2/2) exp(e_i (t3 - t1)/2)    (the e_j, e_m part is (c + d e_i) e_j)
    qi, qj, qk = q[..., i], q[..., j], eps * q[..., k]
    if proper:
        a, b, c, d = w, qi, qj, qk
    else:
        a, b, c, d = w - qj, qi + qk, qj + w, qk - qi
    n = np.sqrt(a * a + b * b)  # hypot is several times slower; no overflow at these sizes
    m = np.sqrt(c * c + d * d)
    middle = 2.0 * np.arctan2(m, n)
    half_sum = np.arctan2(b, a)
    half_diff = np.arctan2(d, c)
    # Tait-Bryan: the last angle is about e_k, the decomposition's third axis is eps e_k
    sign3 = 1.0 if proper else eps
    first = half_sum - half_diff  # t1, the angle applied first
    third = sign3 * (half_sum + half_diff)  # t3, the angle applied last
    at_zero = m <= _LOCK * n
    at_pi = n <= _LOCK * m
    locked = at_zero | at_pi
    if np.any(locked):
        if np.any(at_zero & at_pi):
            raise ValidationError("quat: expected non-zero quaternions, got a zero quaternion")
        # only t1 + t3 (at zero) or t3 - t1 (at pi) is defined: zero the caller's third angle,
        # which is t3 for extrinsic and t1 for intrinsic orders
        total = np.where(at_zero, 2.0 * half_sum, 2.0 * half_diff)
        if extrinsic:
            first = np.where(locked, np.where(at_zero, total, 0.0 - total), first)
            third = np.where(locked, 0.0, third)
        else:
            first = np.where(locked, 0.0, first)
            third = np.where(locked, total if proper or eps > 0 else 0.0 - total, third)
    out = np.empty((*q.shape[:-1], 3))
    out[..., 1] = middle if proper else middle - 0.5 * np.pi
    if extrinsic:
        out[..., 0] = _wrap_in_place(first)
        out[..., 2] = _wrap_in_place(third)
    else:
        out[..., 0] = _wrap_in_place(third)
        out[..., 2] = _wrap_in_place(first)
    return out
