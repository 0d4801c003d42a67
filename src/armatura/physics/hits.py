"""Hit tests on a posed body: rays and segments against the ragdoll's capsules.

:func:`ray_capsule` is the closed form for ``R`` rays against ``C`` capsules at once (arrays
``(R, C)``, no loop over rays): the capsule is the set of points within ``radius`` of the
segment ``a b``, a convex body, so a ray enters it at most once, at the nearest of three
candidates, each kept only where it lies on the capsule's surface:

- the infinite cylinder about ``a b``: with ``u = b - a``, ``w = o - a`` and the ray
  ``o + t d``, the components of ``d`` and ``w`` across the axis give the quadratic
  ``|d_perp|^2 t^2 + 2 (d_perp . w_perp) t + |w_perp|^2 - r^2 = 0``; its first root counts
  where the point projects onto the segment (``0 <= (p - a) . u <= |u|^2``);
- the spheres about ``a`` and ``b`` (``|o + t d - c|^2 = r^2``), first roots counting where
  the point lies beyond that end of the axis.

A ray whose origin is inside a capsule hits it at distance 0 (the origin; the normal points
back along the ray). Distances are along the unit direction (m); rays are unit-normalised
first. The normal at a hit is ``(p - q) / r``, ``q`` the nearest point of the axis.

:func:`hit_test` poses the ragdoll's capsules (:class:`~armatura.physics.RagdollSpec`, body
frames by :func:`~armatura.skeleton.local_to_model`) and reports, per ray, the nearest body hit
within ``max_distance``: the body, its joint, the distance, the point and normal (model frame)
and the point in the body's frame (what :class:`~armatura.physics.Hit` takes). A segment is a
ray from its start with ``max_distance`` its length (:func:`segment_test`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, finite
from armatura.errors import ValidationError
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.skeleton import Pose, local_to_model

__all__ = [
    "BLOCK",
    "HitTest",
    "capsules_world",
    "hit_test",
    "ray_capsule",
    "segment_test",
]

#: Rays per block of :func:`ray_capsule` (a loop over blocks, never over rays): tables of
#: ``BLOCK x C`` numbers stay in the cache, 3 to 4 times faster than one table for 10,000 rays.
BLOCK = 1024


@dataclass(frozen=True, slots=True)
class HitTest:
    """Per ray ``(R,)``: ``hit`` (bool), ``body`` and ``joint`` (-1 where nothing is hit),
    ``distance`` (m along the ray; inf for a miss), ``point`` and ``normal`` ``(R, 3)`` (model
    frame; NaN for a miss) and ``local`` ``(R, 3)``, the point in the body's frame."""

    hit: NDArray[np.bool_]
    body: NDArray[np.int32]
    joint: NDArray[np.int32]
    distance: Float
    point: Float
    normal: Float
    local: Float


def _dot(x: Float, y: Float) -> Float:
    return np.einsum("...i,...i->...", x, y)


def _table(x: Float, y: Float) -> Float:
    """``x (R, 3) . y (C, 3)`` as ``(R, C)``, written out: BLAS is slower on an inner axis of 3."""
    return x[:, :1] * y[:, 0] + x[:, 1:2] * y[:, 1] + x[:, 2:] * y[:, 2]


def ray_capsule(
    origin: ArrayLike, direction: ArrayLike, a: ArrayLike, b: ArrayLike, radius: ArrayLike
) -> Float:
    """Distances ``(R, C)`` along ``R`` rays (``origin``, ``direction`` ``(R, 3)``) to ``C``
    capsules (axis ends ``a``, ``b`` ``(C, 3)``, ``radius (C,)``): where each ray enters each
    capsule, 0 where it starts inside, inf where it misses (module doc)."""
    o = finite(origin, "origin", (3,)).reshape(-1, 1, 3)
    d = finite(direction, "direction", (3,)).reshape(-1, 1, 3)
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(length < 1e-12):
        raise ValidationError("direction: expected non-zero vectors, got a zero direction")
    d = d / length
    a_, b_ = finite(a, "a", (3,)).reshape(1, -1, 3), finite(b, "b", (3,)).reshape(1, -1, 3)
    r = finite(radius, "radius").reshape(1, -1)
    if a_.shape != b_.shape or r.shape[1] != a_.shape[1]:
        raise ValidationError(
            f"a, b, radius: expected (C, 3), (C, 3), (C,), got {a_.shape[1:]}, {b_.shape[1:]}, "
            f"{r.shape[1:]}"
        )
    centre = a_[0].mean(axis=0)  # near the capsules: the expanded squares keep their digits
    o, a_, b_ = o - centre, a_ - centre, b_ - centre
    out = np.empty((len(o), a_.shape[1]))
    for k in range(0, len(o), BLOCK):  # blocks of rays: the tables stay in the cache
        out[k : k + BLOCK] = _block(o[k : k + BLOCK, 0], d[k : k + BLOCK, 0], a_[0], b_[0], r[0])
    return out


def _block(o2: Float, d2: Float, a2: Float, b2: Float, r: Float) -> Float:
    """:func:`ray_capsule` for validated rays ``(R, 3)`` (unit directions) and capsules."""
    u2 = b2 - a2
    # every dot product as an (R, C) table, no (R, C, 3) arrays
    uu = np.einsum("ci,ci->c", u2, u2)
    safe = np.where(uu > 0, uu, 1.0)
    du = _table(d2, u2)
    wu = _table(o2, u2) - np.einsum("ci,ci->c", a2, u2)
    dw = np.einsum("ri,ri->r", d2, o2)[:, None] - _table(d2, a2)
    ww = (
        np.einsum("ri,ri->r", o2, o2)[:, None]
        - 2.0 * _table(o2, a2)
        + np.einsum("ci,ci->c", a2, a2)
    )
    r2 = r * r
    # the cylinder, across the axis
    qa = 1.0 - du * du / safe
    qb = dw - du * wu / safe
    qc = ww - wu * wu / safe - r2
    disc = qb * qb - qa * qc
    ok = (disc >= 0) & (qa > 1e-15) & (uu > 0)
    t_cyl = (-qb - np.sqrt(np.where(ok, disc, 0.0))) / np.where(qa > 1e-15, qa, 1.0)
    along = wu + t_cyl * du
    ok &= (along >= 0) & (along <= uu) & (t_cyl >= 0)
    best = np.where(ok, t_cyl, np.inf)
    # the sphere about a (beyond it: (p - a) . u <= 0), then about b ((p - b) . u >= 0)
    for half, gap, offset, side in ((dw, ww, wu, -1.0), (dw - du, ww - 2 * wu + uu, wu - uu, 1.0)):
        disc = half * half - (gap - r2)
        t_sph = -half - np.sqrt(np.where(disc >= 0, disc, 0.0))
        ok_s = (disc >= 0) & (t_sph >= 0) & (side * (offset + t_sph * du) >= 0)
        best = np.minimum(best, np.where(ok_s, t_sph, np.inf))
    # inside: the origin within radius of the axis segment
    s = np.clip(wu / safe, 0.0, 1.0)
    inside = ww - 2.0 * s * wu + s * s * uu <= r2
    return np.where(inside, 0.0, best)


def capsules_world(spec: RagdollSpec, pose: Pose) -> tuple[Float, Float]:
    """The capsule axis ends ``(B, 3)`` each in the model frame for ``pose (J, .)``."""
    frames = local_to_model(spec.skeleton, pose)[spec.body_joint]
    ends = np.einsum("bij,bkj->bki", frames[:, :3, :3], spec.capsule) + frames[:, None, :3, 3]
    return ends[:, 0], ends[:, 1]


def hit_test(
    spec: RagdollSpec,
    pose: Pose,
    origin: ArrayLike,
    direction: ArrayLike,
    *,
    max_distance: ArrayLike = np.inf,
) -> HitTest:
    """The nearest body each ray ``(..., 3)`` hits within ``max_distance`` (m, broadcast
    over the rays) on the ragdoll in ``pose`` (one pose ``(J, .)``; module doc); the
    fields of the result have the rays' batch shape."""
    if pose.shape != ():
        raise ValidationError(f"pose: expected one pose (J, .), got batch shape {pose.shape}")
    o_in = finite(origin, "origin", (3,))
    d_in = finite(direction, "direction", (3,))
    limit_in = np.asarray(max_distance, dtype=np.float64)
    try:
        batch = np.broadcast_shapes(o_in.shape[:-1], d_in.shape[:-1], limit_in.shape)
    except ValueError:
        raise ValidationError(
            "origin, direction, max_distance: expected shapes that broadcast, got "
            f"{o_in.shape}, {d_in.shape}, {limit_in.shape}"
        ) from None
    if np.any(np.isnan(limit_in)) or np.any(limit_in < 0):
        raise ValidationError("max_distance: expected distances >= 0")
    o = np.broadcast_to(o_in, (*batch, 3)).reshape(-1, 3)
    d = np.broadcast_to(d_in, (*batch, 3)).reshape(-1, 3)
    limit = np.broadcast_to(limit_in, batch).reshape(-1)
    flat = _nearest(spec, pose, o, d, limit)
    return HitTest(
        *(np.reshape(getattr(flat, f), (*batch, *np.shape(getattr(flat, f))[1:])) for f in _FIELDS)
    )


_FIELDS = ("hit", "body", "joint", "distance", "point", "normal", "local")


def _nearest(spec: RagdollSpec, pose: Pose, o: Float, d: Float, limit: Float) -> HitTest:
    """:func:`hit_test` for flat rays ``(R, 3)`` and limits ``(R,)``."""
    frames = local_to_model(spec.skeleton, pose)[spec.body_joint]
    ends = np.einsum("bij,bkj->bki", frames[:, :3, :3], spec.capsule) + frames[:, None, :3, 3]
    a, b = ends[:, 0], ends[:, 1]
    t = ray_capsule(o, d, a, b, spec.radius)
    body = np.argmin(t, axis=1).astype(np.int32)
    rows = np.arange(len(o))
    distance = t[rows, body]
    hit = np.isfinite(distance) & (distance <= limit)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    point = o + np.where(np.isfinite(distance), distance, 0.0)[:, None] * d
    u = (b - a)[body]
    uu = np.maximum(_dot(u, u), 1e-300)
    s = np.clip(_dot(point - a[body], u) / uu, 0.0, 1.0)
    normal = (point - a[body] - s[:, None] * u) / spec.radius[body][:, None]
    normal = np.where((distance == 0)[:, None], -d, normal)
    mine = frames[body]
    local = np.einsum("rji,rj->ri", mine[:, :3, :3], point - mine[:, :3, 3])
    nan = np.full_like(point, np.nan)
    body = np.where(hit, body, -1).astype(np.int32)
    joint = np.where(hit, spec.body_joint[np.maximum(body, 0)], -1).astype(np.int32)
    keep = hit[:, None]
    return HitTest(
        hit, body, joint, np.where(hit, distance, np.inf), np.where(keep, point, nan),
        np.where(keep, normal, nan), np.where(keep, local, nan),
    )  # fmt: skip


def segment_test(spec: RagdollSpec, pose: Pose, start: ArrayLike, end: ArrayLike) -> HitTest:
    """The nearest body each segment ``start -> end`` ``(..., 3)`` touches (a ray from
    ``start`` no longer than the segment); a zero-length segment hits only where it starts
    inside."""
    p = finite(start, "start", (3,))
    q = finite(end, "end", (3,))
    if p.shape != q.shape:
        raise ValidationError(f"start, end: expected the same shape, got {p.shape}, {q.shape}")
    span = q - p
    length = np.linalg.norm(span, axis=-1)
    direction = np.where((length > 1e-12)[..., None], span, np.array([0.0, 1.0, 0.0]))
    return hit_test(spec, pose, p, direction, max_distance=length)
