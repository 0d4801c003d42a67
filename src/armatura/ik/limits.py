"""Joint limits as data, and one vectorized projection every solver calls.

A :class:`JointLimit` describes one joint; :class:`Limits` stacks them for a chain or a skeleton.
Limits act on the *delta* from the rest rotation, ``delta = conj(rest) * q``, whose axes live in
the joint's rest-local frame (the frame its children's offsets are written in). See
``docs/ik.md`` ("Joint limits") and ``docs/conventions.md``.

Kinds (``axis`` is a unit vector in the rest-local frame):

- ``free``: unchanged. ``fixed``: the rest rotation.
- ``hinge`` / ``pivot``: 1 dof about ``axis`` (a pivot's axis is the bone itself): the delta is
  replaced by its twist about ``axis`` (the closest rotation about that axis), whose angle is
  clamped to ``[min_angle, max_angle]`` (to the nearer end, measured round the circle).
- ``ball``: swing-twist about ``axis`` (the bone direction), ``delta == swing * twist``; the
  swing (where the bone points) is kept in the swing cone, the twist in ``[min_angle,
  max_angle]``.
- ``saddle``: the same maths as ``ball``; the presets give it a small twist range.
- ``condyloid`` and ``plane``: swing in the cone, twist forced to 0. ``plane`` is a gliding
  joint: a small tilt of the bone in any direction within the cone and no spin about it.

The swing cone lives in swing-vector space: the rotation vector of the swing, written as
``(s_ref, s_perp)`` = its components along ``ref`` and ``axis x ref`` (radians of swing about
each). The cone is the ellipse ``(s_ref / swing[0])**2 + (s_perp / swing[1])**2 <= 1`` or, when
``polygon`` is given, that convex polygon. A swing outside is moved to the closest point of the
ellipse (or polygon) in that plane; the twist is clamped independently. This is the exact
closest allowed rotation for hinges and pivots and a close approximation for cones.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from math import pi
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_quat
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["JointKind", "JointLimit", "Limits", "default_ref", "project", "violation"]

JointKind = Literal["free", "fixed", "pivot", "hinge", "saddle", "condyloid", "ball", "plane"]
KINDS: tuple[str, ...] = get_args(JointKind)
CONE_KINDS = ("saddle", "condyloid", "ball", "plane")


def default_ref(axis: ArrayLike) -> Float:
    """The default ``ref`` of a cone: ``axis x e`` normalized, ``e`` the coordinate axis least
    aligned with ``axis`` (the first of x, y, z on ties): ``+Y -> -Z``, ``+X -> +Z``,
    ``+Z -> -Y``. The presets pass ``ref`` explicitly."""
    a = np.asarray(axis, dtype=np.float64)
    e = np.eye(3)[int(np.argmin(np.abs(a)))]
    r = np.cross(a, e)
    return r / np.linalg.norm(r)


def _unit3(v: object, name: str) -> tuple[float, float, float]:
    arr = np.asarray(v, dtype=np.float64)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValidationError(f"JointLimit.{name}: expected 3 finite numbers, got {v!r}")
    n = float(np.linalg.norm(arr))
    if n < 1e-12:
        raise ValidationError(f"JointLimit.{name}: expected a non-zero vector, got {v!r}")
    x, y, z = (arr / n).tolist()
    return (x, y, z)


@dataclass(frozen=True, slots=True)
class JointLimit:
    """The allowed rotations of one joint, relative to its rest rotation (see module doc).

    ``axis``: hinge/pivot rotation axis, or the twist axis (bone direction) of a cone kind.
    ``min_angle``/``max_angle``: hinge/pivot range, or the twist range of ``ball``/``saddle``,
    within ``[-pi, pi]``. ``swing``: semi-angles of the elliptical cone about ``ref`` and about
    ``axis x ref``, in ``[0, pi]``. ``ref``: made perpendicular to ``axis`` (default
    :func:`default_ref`). ``polygon``: convex counter-clockwise ``(s_ref, s_perp)`` vertices
    replacing the ellipse. Vectors are normalized on construction.
    """

    kind: JointKind
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    min_angle: float = -pi
    max_angle: float = pi
    swing: tuple[float, float] = (pi, pi)
    ref: tuple[float, float, float] | None = None
    polygon: tuple[tuple[float, float], ...] | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValidationError(f"JointLimit.kind: expected one of {KINDS}, got {self.kind!r}")
        axis = _unit3(self.axis, "axis")
        lo, hi = float(self.min_angle), float(self.max_angle)
        if not (-pi - 1e-12 <= lo <= hi <= pi + 1e-12):
            raise ValidationError(
                f"JointLimit: expected -pi <= min_angle <= max_angle <= pi, got {lo}, {hi}"
            )
        sw = np.asarray(self.swing, dtype=np.float64)
        if sw.shape != (2,) or not np.all((sw >= 0) & (sw <= pi + 1e-12)):
            raise ValidationError(
                f"JointLimit.swing: expected 2 angles in [0, pi], got {self.swing}"
            )
        ref = default_ref(axis) if self.ref is None else np.asarray(_unit3(self.ref, "ref"))
        ref = ref - np.dot(ref, axis) * np.asarray(axis)
        if np.linalg.norm(ref) < 1e-6:
            raise ValidationError(f"JointLimit.ref: expected a vector not parallel to axis {axis}")
        rx, ry, rz = (ref / np.linalg.norm(ref)).tolist()
        polygon = None
        if self.polygon is not None:
            poly = np.asarray(self.polygon, dtype=np.float64)
            if poly.ndim != 2 or poly.shape[1] != 2 or poly.shape[0] < 3:
                raise ValidationError(
                    f"JointLimit.polygon: expected 3 or more (s_ref, s_perp) vertices, got "
                    f"shape {poly.shape}"
                )
            edge = np.roll(poly, -1, axis=0) - poly
            nxt = np.roll(edge, -1, axis=0)
            if np.any(edge[:, 0] * nxt[:, 1] - edge[:, 1] * nxt[:, 0] <= 0):
                raise ValidationError(
                    "JointLimit.polygon: expected convex counter-clockwise vertices"
                )
            polygon = tuple((float(a), float(b)) for a, b in poly)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "min_angle", max(lo, -pi))
        object.__setattr__(self, "max_angle", min(hi, pi))
        object.__setattr__(self, "swing", (min(float(sw[0]), pi), min(float(sw[1]), pi)))
        object.__setattr__(self, "ref", (rx, ry, rz))
        object.__setattr__(self, "polygon", polygon)


@dataclass(frozen=True, slots=True)
class Limits:
    """Per-joint limits stacked into arrays (``None`` entries are ``free``), for :func:`project`.

    Build with :meth:`from_joints`; ``joints`` keeps the :class:`JointLimit` of every joint.
    """

    joints: tuple[JointLimit, ...]
    kinds: tuple[str, ...] = field(init=False, repr=False, compare=False)
    axis: Float = field(init=False, repr=False, compare=False)
    ref: Float = field(init=False, repr=False, compare=False)
    angles: Float = field(init=False, repr=False, compare=False)
    swing: Float = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        joints = tuple(self.joints)
        for j, lim in enumerate(joints):
            if not isinstance(lim, JointLimit):
                raise ValidationError(f"limits: joint {j}: expected a JointLimit, got {lim!r}")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "kinds", tuple(lim.kind for lim in joints))
        for name, attr in (("axis", "axis"), ("ref", "ref"), ("swing", "swing")):
            arr = np.array([getattr(lim, attr) for lim in joints], dtype=np.float64)
            arr = arr.reshape(len(joints), 2 if name == "swing" else 3)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        angles = np.array([(lim.min_angle, lim.max_angle) for lim in joints]).reshape(-1, 2)
        angles.setflags(write=False)
        object.__setattr__(self, "angles", angles)

    @classmethod
    def from_joints(cls, limits: Sequence[JointLimit | None]) -> Limits:
        """Stack ``limits`` (one per joint, ``None`` = free)."""
        return cls(tuple(JointLimit("free") if lim is None else lim for lim in limits))

    def __len__(self) -> int:
        return len(self.joints)

    def select(self, indices: Sequence[int]) -> Limits:
        """The limits of the joints ``indices`` (e.g. a solver's chain out of a skeleton's)."""
        return Limits(tuple(self.joints[int(i)] for i in indices))


def _twist_angle(twist: Float, axis: Float) -> Float:
    """Angle in ``[-pi, pi]`` of the rotation ``twist (..., 4)`` about unit ``axis``."""
    s = np.einsum("...i,...i->...", twist[..., :3], axis)
    w = twist[..., 3]
    return 2.0 * np.arctan2(np.where(w < 0, -s, s), np.abs(w))


def _clamp_circular(angle: Float, lo: Float, hi: Float) -> Float:
    """Clamp ``angle`` to ``[lo, hi]``, to the end nearer round the circle."""
    wrap = 2.0 * pi
    d_lo = np.abs(np.remainder(angle - lo + pi, wrap) - pi)
    d_hi = np.abs(np.remainder(angle - hi + pi, wrap) - pi)
    outside = (angle < lo) | (angle > hi)
    return np.where(outside, np.where(d_lo < d_hi, lo, hi), angle)


def _ellipse_project(
    a: Float, b: Float, ea: Float, eb: Float
) -> tuple[Float, Float, NDArray[np.bool_]]:
    """Closest point of the ellipse ``(a/ea)^2 + (b/eb)^2 <= 1`` to ``(a, b)``; and ``inside``.

    Eberly's method: for outside points solve ``F(t) = (e0 y0/(t+e0^2))^2 + (e1 y1/(t+e1^2))^2
    = 1`` for ``t > 0`` by bisection (monotone, bracketed), in the first quadrant.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        fa = np.where(ea > 0, (a / ea) ** 2, np.where(a == 0, 0.0, np.inf))
        fb = np.where(eb > 0, (b / eb) ** 2, np.where(b == 0, 0.0, np.inf))
    inside = fa + fb <= 1.0
    y0, y1 = np.abs(a), np.abs(b)
    e0, e1 = np.broadcast_to(ea, a.shape), np.broadcast_to(eb, a.shape)
    lo = np.zeros(a.shape)
    hi = np.sqrt((e0 * y0) ** 2 + (e1 * y1) ** 2) + 1.0
    for _ in range(80):
        t = 0.5 * (lo + hi)
        f = (e0 * y0 / (t + e0**2)) ** 2 + (e1 * y1 / (t + e1**2)) ** 2
        lo, hi = np.where(f > 1.0, t, lo), np.where(f > 1.0, hi, t)
    t = 0.5 * (lo + hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = np.where(e0 > 0, e0**2 * y0 / (t + e0**2), 0.0)
        x1 = np.where(e1 > 0, e1**2 * y1 / (t + e1**2), 0.0)
    # land inside: shrink radially by the residual (a few ulps at most)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = np.where(e0 > 0, (x0 / e0) ** 2, 0.0) + np.where(e1 > 0, (x1 / e1) ** 2, 0.0)
    shrink = np.where(g > 1.0, 1.0 / np.sqrt(np.where(g > 1.0, g, 1.0)), 1.0)
    x0, x1 = x0 * shrink, x1 * shrink
    pa = np.where(inside, a, np.copysign(x0, a))
    pb = np.where(inside, b, np.copysign(x1, b))
    return pa, pb, inside


def _polygon_project(a: Float, b: Float, poly: Float) -> tuple[Float, Float, NDArray[np.bool_]]:
    """Closest point of the convex CCW polygon ``poly (V, 2)`` to ``(a, b)``; and ``inside``."""
    p = np.stack([a, b], axis=-1)[..., None, :]  # (..., 1, 2)
    v0, edge = poly, np.roll(poly, -1, axis=0) - poly
    rel = p - v0
    cross = edge[:, 0] * rel[..., 1] - edge[:, 1] * rel[..., 0]
    inside = np.all(cross >= 0.0, axis=-1)
    t = np.clip(np.einsum("...vi,vi->...v", rel, edge) / np.einsum("vi,vi->v", edge, edge), 0, 1)
    closest = v0 + t[..., None] * edge
    d2 = np.einsum("...vi,...vi->...v", closest - p, closest - p)
    best = np.take_along_axis(closest, np.argmin(d2, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    # a point on an edge may round a hair outside: pull it towards the centroid by an ulp or so
    centre = poly.mean(axis=0)
    best = best + (centre - best) * 1e-15
    return np.where(inside, a, best[..., 0]), np.where(inside, b, best[..., 1]), inside


def _project_group(delta: Float, limits: Limits, cols: list[int], kind: str) -> Float:
    """Project the deltas ``(N, k, 4)`` of joints ``cols`` that share ``kind``."""
    if kind == "free":
        return delta
    if kind == "fixed":
        return quat.identity(delta.shape[:-1])
    axis = limits.axis[cols]
    lo, hi = limits.angles[cols, 0], limits.angles[cols, 1]
    if kind in ("hinge", "pivot"):
        _, twist = quat.swing_twist(delta, axis)
        angle = _twist_angle(twist, axis)
        clamped = _clamp_circular(angle, lo, hi)
        rebuilt = quat.from_axis_angle(axis, clamped)
        return np.where((clamped == angle)[..., None], twist, rebuilt)
    swing, twist = quat.swing_twist(delta, axis)
    angle = _twist_angle(twist, axis)
    if kind in ("condyloid", "plane"):
        lo, hi = np.zeros_like(lo), np.zeros_like(hi)
    new_angle = _clamp_circular(angle, lo, hi)
    ref = limits.ref[cols]
    perp = np.cross(axis, ref)
    rv = quat.as_rotvec(swing)
    sa, sb = np.einsum("...i,...i->...", rv, ref), np.einsum("...i,...i->...", rv, perp)
    pa, pb = np.empty_like(sa), np.empty_like(sb)
    inside = np.empty(sa.shape, dtype=bool)
    ellipse = [k for k, c in enumerate(cols) if limits.joints[c].polygon is None]
    if ellipse:
        sw = limits.swing[[cols[k] for k in ellipse]]
        pa[:, ellipse], pb[:, ellipse], inside[:, ellipse] = _ellipse_project(
            sa[:, ellipse], sb[:, ellipse], sw[:, 0], sw[:, 1]
        )
    for k, c in enumerate(cols):  # polygons: a loop over joints, vectorized over the batch
        poly = limits.joints[c].polygon
        if poly is not None:
            pa[:, k], pb[:, k], inside[:, k] = _polygon_project(sa[:, k], sb[:, k], np.array(poly))
    new_swing = quat.from_rotvec(pa[..., None] * ref + pb[..., None] * perp)
    out = quat.multiply(new_swing, quat.from_axis_angle(axis, new_angle))
    keep = inside & (new_angle == angle)
    return np.where(keep[..., None], delta, out)


def _prepare(
    rotations: ArrayLike, limits: Limits, rest: ArrayLike | None
) -> tuple[Float, Float | None]:
    if not isinstance(limits, Limits):
        raise ValidationError(f"limits: expected a Limits, got {type(limits).__name__}")
    q = as_quat(rotations, "rotations")
    if q.ndim < 2 or q.shape[-2] != len(limits):
        raise ValidationError(
            f"rotations: expected shape (..., {len(limits)}, 4) (one per limit), got {q.shape}"
        )
    if not np.all(np.isfinite(q)):
        raise ValidationError("rotations: expected finite numbers, got NaN or inf")
    r = None
    if rest is not None:
        r = as_quat(rest, "rest")
        if r.ndim < 2 or r.shape[-2] != len(limits):
            raise ValidationError(f"rest: expected shape (..., {len(limits)}, 4), got {r.shape}")
        q, r = np.broadcast_arrays(q, r)
    return q, r


def project(rotations: ArrayLike, limits: Limits, *, rest: ArrayLike | None = None) -> Float:
    """The allowed rotations closest to ``rotations (..., J, 4)`` (see the module doc).

    Limits apply to ``delta = conj(rest) * q`` (``rest`` default identity); the result is
    ``rest * projected_delta`` with the sign (hemisphere) of the input. Allowed rotations come
    back unchanged, bit for bit.
    """
    q, r = _prepare(rotations, limits, rest)
    n_joints = len(limits)
    flat = q.reshape(-1, n_joints, 4)
    delta = flat if r is None else quat.multiply(quat.conjugate(r), q).reshape(flat.shape)
    out = flat.copy()
    for kind in KINDS:
        cols = [j for j, k in enumerate(limits.kinds) if k == kind]
        if not cols or kind == "free":
            continue
        d = delta[:, cols]
        p = _project_group(d, limits, cols, kind)
        changed = np.any(p != d, axis=-1)
        full = p if r is None else quat.multiply(r.reshape(flat.shape)[:, cols], p)
        full = np.where(
            (np.einsum("...i,...i->...", full, flat[:, cols]) < 0)[..., None], -full, full
        )
        out[:, cols] = np.where(changed[..., None], full, flat[:, cols])
    return out.reshape(q.shape)


def violation(rotations: ArrayLike, limits: Limits, *, rest: ArrayLike | None = None) -> Float:
    """Radians outside the limits, ``(..., J)``: the angle from each rotation to its
    :func:`project` ion (0 inside)."""
    q, r = _prepare(rotations, limits, rest)
    return quat.angle_between(q, project(q, limits, rest=r))
