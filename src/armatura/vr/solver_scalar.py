"""Plain-float kernels of the three-point solver for one avatar.

:class:`armatura.vr.live.LiveAvatar` with one avatar calls the solver's stages on batches of
one, where a NumPy call costs more than its arithmetic. The functions here are the same
closed forms on Python floats (tuples ``(x, y, z)`` and ``(x, y, z, w)``), term for term
those of :mod:`armatura.vr.solver_math` and :func:`armatura.vr.solver_limbs.chain_ik`, so
they agree with the batch path to rounding (~1e-15; ``math``'s and NumPy's transcendental
functions may differ in the last bit). Degenerate chains (target on the root, pole on the
axis, a straight chain) are left to the batch path: :func:`chain_ik_one` returns None there.
"""

from __future__ import annotations

import math

V3 = tuple[float, float, float]
Q4 = tuple[float, float, float, float]

__all__ = ["chain_ik_one", "multiply", "rotate"]


def multiply(a: Q4, b: Q4) -> Q4:
    """Hamilton product ``a * b`` (:func:`armatura.math.quat.multiply`'s terms)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def conjugate(q: Q4) -> Q4:
    return (-q[0], -q[1], -q[2], q[3])


def cross(a: V3, b: V3) -> V3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def rotate(q: Q4, v: V3) -> V3:
    """``v`` rotated by unit ``q``: ``t = 2 u x v``, ``v + w t + u x t``."""
    u = (q[0], q[1], q[2])
    w = q[3]
    c = cross(u, v)
    t = (2.0 * c[0], 2.0 * c[1], 2.0 * c[2])
    d = cross(u, t)
    return (v[0] + w * t[0] + d[0], v[1] + w * t[1] + d[1], v[2] + w * t[2] + d[2])


def norm(v: V3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def from_axis_angle(axis: V3, angle: float) -> Q4:
    half = 0.5 * angle
    n = norm(axis)
    s = math.sin(half)
    return (axis[0] / n * s, axis[1] / n * s, axis[2] / n * s, math.cos(half))


def from_matrix(m: list[list[float]]) -> Q4:
    """Shepperd's method, ``w >= 0`` (:func:`armatura.vr.solver_math.from_matrix`)."""
    m00, m11, m22 = m[0][0], m[1][1], m[2][2]
    diag = [m00, m11, m22, m00 + m11 + m22]
    c = diag.index(max(diag))  # the first of the largest, as argmax
    q = [0.0, 0.0, 0.0, 0.0]
    if c == 3:
        r = math.sqrt(1.0 + m00 + m11 + m22) * 2.0
        q = [(m[2][1] - m[1][2]) / r, (m[0][2] - m[2][0]) / r, (m[1][0] - m[0][1]) / r, 0.25 * r]
    else:
        i, j, k = c, (c + 1) % 3, (c + 2) % 3
        r = math.sqrt(1.0 + m[i][i] - m[j][j] - m[k][k]) * 2.0
        q[i] = 0.25 * r
        q[j] = (m[j][i] + m[i][j]) / r
        q[k] = (m[k][i] + m[i][k]) / r
        q[3] = (m[k][j] - m[j][k]) / r
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    x, y, z, w = q[0] / n, q[1] / n, q[2] / n, q[3] / n
    flip = w < 0.0
    if w == 0.0:
        first = next((e for e in (x, y, z) if e != 0.0), 0.0)
        flip = first < 0.0
    return (-x, -y, -z, -w) if flip else (x, y, z, w)


def _sub(a: V3, b: V3) -> V3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _scale(v: V3, s: float) -> V3:
    return (v[0] * s, v[1] * s, v[2] * s)


def _div(v: V3, s: float) -> V3:
    return (v[0] / s, v[1] / s, v[2] / s)


def _dot(a: V3, b: V3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def chain_ik_one(
    parent_rotation: Q4,
    parent_position: V3,
    offsets: list[list[float]],
    rotations: list[list[float]],
    target: V3,
    pole: V3,
    tolerance: float | None = None,
    soft: float = 0.0,
) -> tuple[Q4, Q4, bool] | None:
    """:func:`armatura.vr.solver_limbs.chain_ik` of one chain: the local rotations of upper
    and lower and ``reached``, or None where the chain is degenerate (see the module
    docstring)."""
    o0, o1, o2 = (tuple(o) for o in offsets)
    r0, r1 = tuple(rotations[0]), tuple(rotations[1])
    upper_model = multiply(parent_rotation, r0)  # type: ignore[arg-type]
    pa = rotate(parent_rotation, o0)  # type: ignore[arg-type]
    a = (parent_position[0] + pa[0], parent_position[1] + pa[1], parent_position[2] + pa[2])
    ab = rotate(upper_model, o1)  # type: ignore[arg-type]
    lower_model = multiply(upper_model, r1)  # type: ignore[arg-type]
    bc = rotate(lower_model, o2)  # type: ignore[arg-type]
    len_a, len_b = norm(ab), norm(bc)
    reach = len_a + len_b
    ab_u = _div(ab, len_a)
    to_target = _sub(target, a)
    dist = norm(to_target)
    if dist <= 1e-9 * reach:
        return None
    u = _div(to_target, dist)
    to_pole = _sub(pole, a)
    along = _dot(to_pole, u)
    across = (to_pole[0] - along * u[0], to_pole[1] - along * u[1], to_pole[2] - along * u[2])
    width = norm(across)
    if width <= 1e-9 * reach:
        return None
    v = _div(across, width)
    if soft <= 0.0:
        d_soft = min(dist, reach)
    else:
        s = soft * reach
        h = reach - s
        d_soft = h + s * (1.0 - math.exp(-(dist - h) / s)) if dist > h else dist
    d_eff = min(max(d_soft, abs(len_a - len_b)), reach)
    gap = reach - d_eff
    one_minus = (len_b - len_a + d_eff) * gap / max(2.0 * len_a * d_eff, 1e-12)
    root_angle = 2.0 * math.asin(math.sqrt(min(max(0.5 * one_minus, 0.0), 1.0)))
    if not d_eff > 1e-12:
        root_angle = 0.0
    one_plus = gap * (reach + d_eff) / (2.0 * len_a * len_b)
    interior = math.pi - 2.0 * math.asin(math.sqrt(min(max(0.5 * one_plus, 0.0), 1.0)))
    cr, sr = math.cos(root_angle), math.sin(root_angle)
    b_dir = (cr * u[0] + sr * v[0], cr * u[1] + sr * v[1], cr * u[2] + sr * v[2])
    bent = cross(ab, bc)
    bent_norm = norm(bent)
    if bent_norm <= 1e-9 * len_a * len_b:
        return None
    normal = _div(bent, bent_norm)
    interior_now = math.atan2(bent_norm, _dot(_scale(ab, -1.0), bc))
    bend = from_axis_angle(normal, interior_now - interior)
    target_normal = cross(v, u)
    c1, c2 = cross(b_dir, target_normal), cross(ab_u, normal)
    rot = [
        [b_dir[i] * ab_u[k] + target_normal[i] * normal[k] + c1[i] * c2[k] for k in range(3)]
        for i in range(3)
    ]
    swing = from_matrix(rot)
    new_upper = multiply(swing, upper_model)
    upper_local = multiply(conjugate(parent_rotation), new_upper)
    lower_new = multiply(bend, lower_model)
    lower_local = multiply(conjugate(upper_model), lower_new)
    new_lower = multiply(new_upper, lower_local)
    e1, e2 = rotate(new_upper, o1), rotate(new_lower, o2)  # type: ignore[arg-type]
    end = (a[0] + e1[0] + e2[0], a[1] + e1[1] + e2[1], a[2] + e1[2] + e2[2])
    error = norm(_sub(end, target))
    tol = 1e-6 * reach if tolerance is None else tolerance
    return upper_local, lower_local, error <= tol


def canonical(q: Q4) -> Q4:
    """The representative with ``w >= 0`` (:func:`armatura.math.quat.canonical`)."""
    flip = q[3] < 0.0
    if q[3] == 0.0:
        flip = next((e for e in q[:3] if e != 0.0), 0.0) < 0.0
    return (-q[0], -q[1], -q[2], -q[3]) if flip else q


def power(q: Q4, fraction: float) -> Q4:
    """``q ** fraction`` (:func:`armatura.vr.solver_filters.power`: the rotation vector of the
    canonical ``q`` scaled, and back)."""
    x, y, z, w = canonical(q)
    s = math.sqrt(x * x + y * y + z * z)
    k = math.atan2(s, w) / (s if s > 0.0 else 1.0)
    rx, ry, rz = 2.0 * (x * k) * fraction, 2.0 * (y * k) * fraction, 2.0 * (z * k) * fraction
    hx, hy, hz = rx * 0.5, ry * 0.5, rz * 0.5
    theta = math.sqrt(hx * hx + hy * hy + hz * hz)
    sinc = math.sin(theta) / theta if theta != 0.0 else 1.0
    return (hx * sinc, hy * sinc, hz * sinc, math.cos(theta))
