"""Spring-bone collision: tails kept outside sphere and capsule colliders, at any speed.

A tail lies on the sphere of its bone (centre: the head joint, radius: the bone length). A
collider is a capsule (a segment swept by a ball; a sphere is a segment of length zero), and a
tail of hit radius ``h`` is inside a collider of radius ``r`` when its distance to the segment
is below ``r + h``.

:func:`push_out` moves a tail that is inside to the nearest point of its bone sphere outside
the ball about the nearest segment point: along the great circle away from that ball (the
exact projection for a sphere; repeated for a capsule, whose nearest point moves). VRM's
reference pushes radially and then restores the bone length, which can put the tail back in
(or into another collider); this projection keeps the length and leaves the ball. Tails still
inside after a few rounds (trapped between colliders) take the nearest of a fixed set of
directions that lies outside every collider; a tail whose whole bone sphere lies inside a
collider (its head within it) cannot get out and is reported.

:func:`sweep` is continuous: the frame is cut into sub-steps so short that no tail moves,
relative to any collider, by more than 0.9 ``(r + h)`` in one of them (the head, the bone
length, the tail's direction and both ends of each collider moving linearly through the
frame), and the tail follows the frame's path by increments, pushed out at each sub-step. A
tail therefore cannot cross a collider between frames, however fast either moves.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float

__all__ = ["MAX_SUBSTEPS", "inside", "push_out", "sweep"]

#: Most sub-steps of one frame (relative motion per frame up to 5,000 collider radii).
MAX_SUBSTEPS = 10_000
#: Largest relative motion of a sub-step, as a share of ``r + h``: below 1, a tail that starts
#: outside cannot pass the collider's axis in one sub-step, so the push sends it back out on
#: the side it came from.
STEP = 0.9
#: Rounds of projection before the fallback search.
ROUNDS = 8
Bool = NDArray[np.bool_]


def _fibonacci(count: int) -> Float:
    """``count`` unit vectors spread evenly over the sphere."""
    k = np.arange(count) + 0.5
    y = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - y * y)
    phi = k * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), y, r * np.sin(phi)], axis=-1)


_DIRECTIONS = _fibonacci(1024)


def _unit(v: Float, fallback: Float) -> Float:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-300, v / np.where(n > 1e-300, n, 1.0), fallback)


def _nearest(points: Float, ends: Float) -> Float:
    """Nearest points ``(..., K, 3)`` of segments ``ends (K, 2, 3)`` (or ``(..., K, 2, 3)``)
    to ``points (..., 3)``."""
    a, b = ends[..., 0, :], ends[..., 1, :]
    ab = b - a
    p = points[..., None, :]
    den = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(den > 0.0, den, 1.0)
    return a + np.clip(t, 0.0, 1.0)[..., None] * ab


def _clearance(points: Float, ends: Float, reach: Float, mask: Bool) -> Float:
    """Distance of each point to each collider minus ``reach`` ``(n, K)``; +inf where masked
    off (negative: inside)."""
    gap = np.linalg.norm(points[..., None, :] - _nearest(points, ends), axis=-1) - reach
    return np.where(mask, gap, np.inf)


def inside(points: Float, ends: Float, reach: Float, mask: Bool) -> Bool:
    """Which of ``points (n, 3)`` lie inside one of their colliders (``reach (n, K)``: collider
    radius plus hit radius; ``mask (n, K)``: the colliders each point collides with)."""
    if ends.shape[-3] == 0:
        return np.zeros(points.shape[0], dtype=bool)
    return np.any(_clearance(points, ends, reach, mask) < 0.0, axis=-1)


def _margin(reach: Float) -> Float:
    return reach * (1.0 + 1e-9) + 1e-12


def _off_cap(tail: Float, head: Float, length: Float, centre: Float, reach: Float) -> Float:
    """``tail`` (on the sphere ``head, length``) moved along the great circle away from the
    ball ``centre, reach`` to its rim (rows whose sphere lies wholly inside stay put)."""
    a = centre - head
    d = np.linalg.norm(a, axis=-1)
    c = a / np.where(d > 0.0, d, 1.0)[..., None]
    r = _margin(reach)
    cos_cap = (length * length + d * d - r * r) / np.where(d > 0.0, 2.0 * length * d, 1.0)
    ok = (d > 0.0) & (cos_cap > -1.0)
    cos_cap = np.clip(cos_cap, -1.0, 1.0)
    u = (tail - head) / length[..., None]
    along = np.einsum("...i,...i->...", u, c)
    side = u - along[..., None] * c
    # a tail straight at the ball's centre leaves along any perpendicular
    other = np.where(np.abs(c[..., :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    perpendicular = np.stack(
        [c[..., 1] * other[..., 2] - c[..., 2] * other[..., 1],
         c[..., 2] * other[..., 0] - c[..., 0] * other[..., 2],
         c[..., 0] * other[..., 1] - c[..., 1] * other[..., 0]], axis=-1,
    )  # fmt: skip
    side = _unit(side, _unit(perpendicular, c))
    sin_cap = np.sqrt(1.0 - cos_cap * cos_cap)
    moved = head + length[..., None] * (c * cos_cap[..., None] + side * sin_cap[..., None])
    return np.where((ok & (along > cos_cap))[..., None], moved, tail)


def push_out(
    tail: Float, head: Float, length: Float, ends: Float, reach: Float, mask: Bool
) -> tuple[Float, Bool]:
    """Tails ``(n, 3)`` on their bone spheres moved out of their colliders (ends ``(K, 2, 3)``
    or one set per tail ``(n, K, 2, 3)``; see the module doc); returns the tails and which are
    still inside (a bone within a collider)."""
    if ends.shape[-3] == 0 or not mask.any():
        return tail, np.zeros(tail.shape[0], dtype=bool)
    ends = np.broadcast_to(ends, (tail.shape[0], *ends.shape[-3:]))
    rows = np.arange(tail.shape[0])
    for _ in range(ROUNDS):
        gap = _clearance(tail, ends, reach, mask)
        worst = np.argmin(gap, axis=-1)
        bad = gap[rows, worst] < 0.0
        if not bad.any():
            return tail, bad
        b = np.flatnonzero(bad)
        centre = _nearest(tail[b], ends[b])[np.arange(b.size), worst[b]]
        tail = tail.copy()
        tail[b] = _off_cap(tail[b], head[b], length[b], centre, reach[b, worst[b]])
    bad = inside(tail, ends, reach, mask)
    if bad.any():  # trapped tails only: rare, and few; every direction at once
        b = np.flatnonzero(bad)
        points = head[b, None] + length[b, None, None] * _DIRECTIONS  # (b, M, 3)
        gap = _clearance(points, ends[b, None], _margin(reach[b, None]), mask[b, None])
        free = np.all(gap >= 0.0, axis=-1)  # (b, M)
        u = (tail[b] - head[b]) / length[b, None]
        best = np.argmax(np.where(free, u @ _DIRECTIONS.T, -np.inf), axis=-1)
        found = free.any(axis=-1)
        tail = tail.copy()
        tail[b[found]] = points[found, best[found]]
        bad[b[found]] = False
    return tail, bad


def _lerp(a: Float, b: Float, s: float) -> Float:
    return a + (b - a) * s


def sweep(
    tail0: Float,
    head0: Float,
    head1: Float,
    target: Float,
    ends0: Float,
    ends1: Float,
    reach: Float,
    mask: Bool,
) -> tuple[Float, Bool, int]:
    """Tails ``(n, 3)`` carried from ``tail0`` (outside, on the sphere about ``head0``) toward
    ``target`` (on the sphere about ``head1``) while the colliders move from ``ends0`` to
    ``ends1 (K, 2, 3)``, never inside one at a sub-step (see the module doc). Returns the
    tails, which are inside at the end (a bone within a collider) and the sub-step count."""
    n = tail0.shape[0]
    if ends0.shape[0] == 0 or not mask.any():
        return target, np.zeros(n, dtype=bool), 1
    length0 = np.linalg.norm(tail0 - head0, axis=-1)
    length1 = np.linalg.norm(target - head1, axis=-1)
    u0 = (tail0 - head0) / length0[:, None]
    u1 = (target - head1) / length1[:, None]
    moved = np.linalg.norm(ends1 - ends0, axis=-1).max(axis=-1)  # (K,): any segment point
    tail_bound = (
        np.linalg.norm(head1 - head0, axis=-1)
        + np.pi * np.maximum(length0, length1) * np.linalg.norm(u1 - u0, axis=-1)
        + 2.0 * np.abs(length1 - length0)
    )
    relative = tail_bound[:, None] + moved[None, :]  # (n, K)
    # each tail's own sub-step count, set by the pairs that can meet during the frame (a
    # tail's result does not depend on the other tails swept with it); pairs that cannot
    # meet are left out of the sub-steps
    near = mask & (_clearance(tail0, ends0, reach, mask) <= relative)
    if not near.any():
        tail, stuck = push_out(target, head1, length1, ends1, reach, mask)
        return tail, stuck, 1
    ends_all, reach_all = ends1, reach
    steps = np.where(near, np.ceil(relative / (STEP * np.maximum(reach, 1e-12))), 1.0)
    counts = np.clip(steps.max(axis=-1), 1, MAX_SUBSTEPS).astype(np.int64)
    # each tail's near colliders only, first in its row: (n, m) with m the most of any tail
    width = int(near.sum(axis=-1).max())
    order = np.argsort(~near, axis=-1, kind="stable")[:, :width]
    near = np.take_along_axis(near, order, axis=-1)
    reach = np.take_along_axis(reach, order, axis=-1)
    ends0, ends1 = ends0[order], ends1[order]  # (n, m, 2, 3)
    tail, path = tail0.copy(), tail0.copy()
    stuck = np.zeros(n, dtype=bool)
    for i in range(1, int(counts.max()) + 1):
        rows = np.flatnonzero(counts >= i)
        s = (i / counts[rows])[:, None]
        head = _lerp(head0[rows], head1[rows], s)
        length = _lerp(length0[rows], length1[rows], s[:, 0])
        u = _unit(_lerp(u0[rows], u1[rows], s), u1[rows])
        point = head + length[:, None] * u
        moved_tail = tail[rows] + (point - path[rows])
        path[rows] = point
        moved_tail = head + length[:, None] * _unit(moved_tail - head, u)
        ends = _lerp(ends0[rows], ends1[rows], s[:, :, None, None])
        tail[rows], stuck[rows] = push_out(moved_tail, head, length, ends, reach[rows], near[rows])
    # the pushes are not in the bound: a last look at every collider of each tail
    tail, stuck = push_out(tail, head1, length1, ends_all, reach_all, mask)
    return tail, stuck, int(counts.max())
