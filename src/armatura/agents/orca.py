"""ORCA: optimal reciprocal collision avoidance (van den Berg, Guy, Lin, Manocha, "Reciprocal
n-body collision avoidance", ISRR 2009 / STAR 70, 2011), vectorized over agents.

For agents A and B, the velocity obstacle ``VO^tau_{A|B}`` is the set of relative velocities that
collide within ``tau`` seconds: a cone from the origin tangent to the disc of radius ``rA + rB``
around ``(pB - pA)``, truncated by the disc of radius ``(rA + rB) / tau`` around
``(pB - pA) / tau``. ``u`` is the smallest change of the relative velocity that leaves it, ``n``
its outward normal; A's ORCA half-plane is ``{v : (v - (vA + f u)) . n >= 0}`` with
responsibility ``f = 1/2`` (reciprocal) or ``f = 1`` when B does not yield (the player, or an
agent that cannot move). When A and B already overlap, the truncation uses the step ``dt``
instead of ``tau`` so the overlap is resolved within one step (RVO2's ``invTimeStep`` branch).

Static obstacle edges give lines (:mod:`armatura.agents.orca_obstacles`) with
``obstacle_time_horizon`` following the algorithm of RVO2's
``Agent::computeNewVelocity``: edges already covered by earlier obstacle lines are skipped;
a touching edge or convex vertex gives a line through the origin; otherwise the velocity is
projected onto the truncated cone of the edge (cut-off circles, legs, cut-off line), with legs
replaced by the neighbouring edge at convex vertices (foreign legs add no line) and by the edge
itself at concave ones.

Lines are ``point`` + unit ``direction`` with the permitted side on the left; the new velocity is
:func:`armatura.agents.orca_lp.linear_program2` over them, falling back to
:func:`~armatura.agents.orca_lp.linear_program3` where infeasible. Obstacle lines come first and
stay hard in the fallback. Non-yielding agents ignore everyone: they keep their preferred
velocity (limited to their maximum speed).
"""

from __future__ import annotations

from types import ModuleType

import numpy as np
from numpy.typing import NDArray

from armatura import _kernels
from armatura._checks import Float
from armatura.agents import plane
from armatura.agents.obstacles import Obstacles
from armatura.agents.orca_lp import EPSILON, linear_program2, linear_program3
from armatura.agents.orca_obstacles import obstacle_lines

__all__ = ["COMPILED_MINIMUM", "agent_lines", "compiled", "obstacle_lines", "orca_velocities"]

#: the least agents a step hands to the compiled kernels (:mod:`armatura._kernels`: numba,
#: the ``fast`` extra); below it, or with ``ARMATURA_KERNELS=numpy``, the numpy code runs
COMPILED_MINIMUM = 64
#: agents from which the compiled ORCA kernel splits the crowd over threads
PARALLEL_MINIMUM = 4096


def compiled(count: int) -> ModuleType | None:
    """The compiled crowd kernels (``armatura.agents._orca_numba``) when the numba engine is
    in force and ``count`` agents are worth it, else None (numba is not even imported)."""
    if count < COMPILED_MINIMUM:
        return None
    return _kernels.compiled_module("armatura.agents._orca_numba")


def agent_lines(
    positions: Float,
    velocities: Float,
    radii: Float,
    neighbors: NDArray[np.intp],
    responsibility: Float,
    *,
    time_horizon: float | Float,
    dt: float,
    margins: Float | None = None,
) -> tuple[Float, Float]:
    """ORCA lines ``(points (N, K, 2), directions (N, K, 2))`` of each agent against its
    ``neighbors (N, K)``, taking ``responsibility (N, K)`` (1/2 reciprocal, 1 alone) of ``u``.
    ``time_horizon`` is a float or per pair ``(N, K)``; ``margins (N, K)`` (m) are added to
    the pairs' radius sums (personal spaces, :mod:`armatura.agents.personal_space`)."""
    n, k = neighbors.shape
    rel_p = positions[neighbors] - positions[:, None, :]
    rel_v = velocities[:, None, :] - velocities[neighbors]
    dist2 = plane.dot(rel_p, rel_p)
    r = radii[:, None] + radii[neighbors]
    if margins is not None:
        r = r + margins
    r2 = r * r
    collide = dist2 <= r2
    inv_t = np.where(collide, 1.0 / dt, 1.0 / time_horizon)
    w = rel_v - inv_t[..., None] * rel_p
    w_len2 = plane.dot(w, w)
    dot1 = plane.dot(w, rel_p)
    circle = collide | ((dot1 < 0) & (dot1 * dot1 > r2 * w_len2))
    # coincident agents with equal velocities: w = 0; push the pair apart along a direction that
    # is antisymmetric in (i, j), so the two take opposite sides
    i = np.broadcast_to(np.arange(n)[:, None], (n, k))
    angle = 2.399963229728653 * (i + neighbors)
    fallback = np.stack([np.cos(angle), np.sin(angle)], axis=-1) * np.sign(i - neighbors)[..., None]
    w_len = np.sqrt(w_len2)
    tiny = w_len <= EPSILON * 1e-3
    unit_w = np.where(tiny[..., None], fallback, w / np.maximum(w_len, 1e-300)[..., None])
    w_len = np.where(tiny, 0.0, w_len)
    dir_c = plane.perp(unit_w)
    u_c = ((r * inv_t - w_len)[..., None]) * unit_w
    # legs (no collision, projection on the cone's sides)
    leg = np.sqrt(np.maximum(dist2 - r2, 0.0))
    inv_d2 = 1.0 / np.maximum(dist2, 1e-300)
    x, y = rel_p[..., 0], rel_p[..., 1]
    left = plane.det(rel_p, w) > 0
    lx = np.where(left, x * leg - y * r, -(x * leg + y * r)) * inv_d2
    ly = np.where(left, x * r + y * leg, -(-x * r + y * leg)) * inv_d2
    dir_l = np.stack([lx, ly], axis=-1)
    u_l = plane.dot(rel_v, dir_l)[..., None] * dir_l - rel_v
    direction = np.where(circle[..., None], dir_c, dir_l)
    u = np.where(circle[..., None], u_c, u_l)
    point = velocities[:, None, :] + responsibility[..., None] * u
    return point, direction


def _c(a: Float) -> Float:
    return np.ascontiguousarray(a, dtype=np.float64)


def orca_velocities(
    positions: Float,
    velocities: Float,
    radii: Float,
    max_speeds: Float,
    yields: NDArray[np.bool_],
    preferred: Float,
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    *,
    dt: float,
    time_horizon: float | Float,
    obstacle_time_horizon: float,
    obstacles: Obstacles | None = None,
    margins: Float | None = None,
    right_of_way: NDArray[np.bool_] | None = None,
) -> Float:
    """New velocities ``(N, 2)``: for each yielding agent the ORCA optimum (see the module
    docstring); for each non-yielding agent its preferred velocity within its maximum speed.
    ``time_horizon`` and ``margins`` as in :func:`agent_lines`. Agents with ``right_of_way
    (N,)`` take no part in avoiding the movable agents without it, who take the whole of it
    (as they do for a non-yielding agent); they avoid each other half and half, avoid the
    non-yielding and standing agents wholly, and keep to their obstacle lines like any
    yielding agent."""
    n = len(positions)
    ahead = np.zeros(n, dtype=bool) if right_of_way is None else right_of_way
    if obstacles is not None and obstacles.vertex_count:
        op, od, oa = obstacle_lines(
            positions, velocities, radii, max_speeds, obstacles, time_horizon=obstacle_time_horizon
        )
    else:
        op, od, oa = np.zeros((n, 0, 2)), np.zeros((n, 0, 2)), np.zeros((n, 0), dtype=bool)
    kernel = compiled(n)
    if kernel is not None:
        k = neighbors.shape[1]
        out = np.empty((n, 2))
        args = (
            _c(positions), _c(velocities), _c(radii), _c(max_speeds), np.ascontiguousarray(yields),
            np.ascontiguousarray(ahead, dtype=np.bool_), _c(preferred),
            np.ascontiguousarray(neighbors, dtype=np.intp), np.ascontiguousarray(valid),
            np.zeros((n, k)) if margins is None else _c(margins),
            _c(np.broadcast_to(time_horizon, (n, k))), float(dt), _c(op), _c(od),
            np.ascontiguousarray(oa), out,
        )  # fmt: skip
        if n >= PARALLEL_MINIMUM and _kernels.parallel():
            kernel.orca_parallel(*args, _kernels.threads())
        else:
            kernel.orca_serial(*args, 0, n)
        return out
    movable = yields & (max_speeds > 0)
    # half each between movable agents of the same standing; all of it toward the others
    same = ahead[neighbors] == ahead[:, None]
    responsibility = np.where(movable[neighbors] & same, 0.5, 1.0)
    ap, ad = agent_lines(
        positions, velocities, radii, neighbors, responsibility, time_horizon=time_horizon,
        dt=dt, margins=margins,
    )  # fmt: skip
    # an agent with the right of way leaves the movable agents without it to avoid it
    aa = valid & yields[:, None] & ~(ahead[:, None] & movable[neighbors] & ~same)
    oa = oa & yields[:, None]
    hard = op.shape[1]
    points = np.concatenate([op, ap], axis=1)
    dirs = np.concatenate([od, ad], axis=1)
    active = np.concatenate([oa, aa], axis=1)
    result, fail = linear_program2(points, dirs, active, max_speeds, preferred)
    stuck = np.flatnonzero(fail < active.shape[1])
    if stuck.size:
        result[stuck] = linear_program3(
            points[stuck],
            dirs[stuck],
            active[stuck],
            hard,
            fail[stuck],
            max_speeds[stuck],
            result[stuck],
        )
    return result
