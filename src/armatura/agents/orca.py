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

Static obstacle edges give lines with ``obstacle_time_horizon`` following the algorithm of RVO2's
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

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from armatura.agents.obstacles import Obstacles
from armatura.agents.orca_lp import EPSILON, linear_program2, linear_program3

__all__ = ["agent_lines", "obstacle_lines", "orca_velocities"]

Float = NDArray[np.float64]


def _det(a: Float, b: Float) -> Float:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _dot(a: Float, b: Float) -> Float:
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1]


def _perp(a: Float) -> Float:
    """``a`` turned a quarter right: ``(a.y, -a.x)``."""
    return np.stack([a[..., 1], -a[..., 0]], axis=-1)


def agent_lines(
    positions: Float,
    velocities: Float,
    radii: Float,
    neighbors: NDArray[np.intp],
    responsibility: Float,
    *,
    time_horizon: float,
    dt: float,
) -> tuple[Float, Float]:
    """ORCA lines ``(points (N, K, 2), directions (N, K, 2))`` of each agent against its
    ``neighbors (N, K)``, taking ``responsibility (N, K)`` (1/2 reciprocal, 1 alone) of ``u``."""
    n, k = neighbors.shape
    rel_p = positions[neighbors] - positions[:, None, :]
    rel_v = velocities[:, None, :] - velocities[neighbors]
    dist2 = _dot(rel_p, rel_p)
    r = radii[:, None] + radii[neighbors]
    r2 = r * r
    collide = dist2 <= r2
    inv_t = np.where(collide, 1.0 / dt, 1.0 / time_horizon)
    w = rel_v - inv_t[..., None] * rel_p
    w_len2 = _dot(w, w)
    dot1 = _dot(w, rel_p)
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
    dir_c = _perp(unit_w)
    u_c = ((r * inv_t - w_len)[..., None]) * unit_w
    # legs (no collision, projection on the cone's sides)
    leg = np.sqrt(np.maximum(dist2 - r2, 0.0))
    inv_d2 = 1.0 / np.maximum(dist2, 1e-300)
    x, y = rel_p[..., 0], rel_p[..., 1]
    left = _det(rel_p, w) > 0
    lx = np.where(left, x * leg - y * r, -(x * leg + y * r)) * inv_d2
    ly = np.where(left, x * r + y * leg, -(-x * r + y * leg)) * inv_d2
    dir_l = np.stack([lx, ly], axis=-1)
    u_l = _dot(rel_v, dir_l)[..., None] * dir_l - rel_v
    direction = np.where(circle[..., None], dir_c, dir_l)
    u = np.where(circle[..., None], u_c, u_l)
    point = velocities[:, None, :] + responsibility[..., None] * u
    return point, direction


def _obstacle_candidates(
    positions: Float, reach: Float, obstacles: Obstacles
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.bool_]]:
    """Agents near an obstacle ``(A,)``, their facing edges in reach sorted by distance
    ``(A, S)`` and which slots are real."""
    a = obstacles.vertices
    b = a[obstacles.next]
    d = b - a
    lengths = np.linalg.norm(d, axis=1)
    # agents within reach of any edge: a k-d tree over points sampled along the edges
    spacing = max(float(np.min(reach)), 0.05)
    samples = [
        a[e] + np.linspace(0.0, 1.0, int(np.ceil(lengths[e] / spacing)) + 1)[:, None] * d[e]
        for e in range(len(a))
    ]
    tree = cKDTree(np.concatenate(samples))
    dist, _ = tree.query(positions, k=1, distance_upper_bound=float(np.max(reach)) + spacing)
    agents = np.flatnonzero(np.isfinite(dist))
    if agents.size == 0:
        return agents, np.zeros((0, 0), np.intp), np.zeros((0, 0), bool)
    p = positions[agents][:, None, :]
    rel = p - a
    s = np.clip(_dot(rel, d) / (lengths * lengths), 0.0, 1.0)
    off = rel - s[..., None] * d
    dist2 = _dot(off, off)
    facing = _det(a - p, b - a) < 0  # RVO2: agent strictly on the right (free) side
    ok = facing & (dist2 < (reach[agents] ** 2)[:, None])
    slots = int(np.max(np.sum(ok, axis=1)))
    order = np.argsort(np.where(ok, dist2, np.inf), axis=1, kind="stable")[:, :slots]
    return agents, order, np.take_along_axis(ok, order, axis=1)


def obstacle_lines(
    positions: Float,
    velocities: Float,
    radii: Float,
    max_speeds: Float,
    obstacles: Obstacles,
    *,
    time_horizon: float,
) -> tuple[Float, Float, NDArray[np.bool_]]:
    """RVO2's obstacle ORCA lines ``(points (N, S, 2), directions (N, S, 2), active (N, S))``."""
    n = len(positions)
    reach = time_horizon * max_speeds + radii
    agents, edges, real = _obstacle_candidates(positions, reach, obstacles)
    s_count = edges.shape[1]
    points = np.zeros((n, s_count, 2))
    dirs = np.zeros((n, s_count, 2))
    dirs[..., 0] = 1.0
    active = np.zeros((n, s_count), dtype=bool)
    if s_count == 0:
        return points, dirs, active
    inv_t = 1.0 / time_horizon
    pos, vel, rad = positions[agents], velocities[agents], radii[agents]
    r2 = rad * rad
    verts, unit, convex = obstacles.vertices, obstacles.unit_directions, obstacles.convex
    lp = np.zeros((len(agents), s_count, 2))
    ld = np.zeros((len(agents), s_count, 2))
    la = np.zeros((len(agents), s_count), dtype=bool)
    for k in range(s_count):
        o1 = edges[:, k]
        o2 = obstacles.next[o1]
        rel1 = verts[o1] - pos
        rel2 = verts[o2] - pos
        live = real[:, k].copy()
        if k:
            # already covered by an earlier obstacle line?
            lpk, ldk = lp[:, :k], ld[:, :k]
            c1 = _det(inv_t * rel1[:, None, :] - lpk, ldk) - (inv_t * rad)[:, None] >= -EPSILON
            c2 = _det(inv_t * rel2[:, None, :] - lpk, ldk) - (inv_t * rad)[:, None] >= -EPSILON
            live &= ~np.any(la[:, :k] & c1 & c2, axis=1)
        d1, d2 = _dot(rel1, rel1), _dot(rel2, rel2)
        vec = verts[o2] - verts[o1]
        s = _dot(-rel1, vec) / _dot(vec, vec)
        dline = _dot(-rel1 - s[:, None] * vec, -rel1 - s[:, None] * vec)
        out_p = np.zeros((len(agents), 2))
        out_d = np.zeros((len(agents), 2))
        add = np.zeros(len(agents), dtype=bool)
        # collisions: a line through the origin
        hit1 = live & (s < 0) & (d1 <= r2)
        hit2 = live & ~hit1 & (s > 1) & (d2 <= r2)
        hit_e = live & ~hit1 & ~hit2 & (s >= 0) & (s < 1) & (dline <= r2)
        m = hit1 & convex[o1]
        out_d[m] = -_perp(rel1[m]) / np.sqrt(d1[m])[:, None]
        add |= m
        m = hit2 & convex[o2] & (_det(rel2, unit[o2]) >= 0)
        out_d[m] = -_perp(rel2[m]) / np.sqrt(d2[m])[:, None]
        add |= m
        out_d[hit_e] = -unit[o1[hit_e]]
        add |= hit_e
        live &= ~(hit1 | hit2 | hit_e)
        # legs; oblique views where one vertex defines the velocity obstacle
        left_only = (s < 0) & (dline <= r2)
        right_only = ~left_only & (s > 1) & (dline <= r2)
        live &= ~(left_only & ~convex[o1]) & ~(right_only & ~convex[o2])
        o1v = np.where(right_only, o2, o1)
        o2v = np.where(left_only, o1, o2)
        single = o1v == o2v
        rel_l = verts[o1v] - pos
        rel_r = verts[o2v] - pos
        dl2, dr2 = _dot(rel_l, rel_l), _dot(rel_r, rel_r)
        leg_l = np.sqrt(np.maximum(dl2 - r2, 0.0))
        leg_r = np.sqrt(np.maximum(dr2 - r2, 0.0))
        inv_l, inv_r = 1.0 / np.maximum(dl2, 1e-300), 1.0 / np.maximum(dr2, 1e-300)
        left_leg = (
            np.stack(
                [rel_l[:, 0] * leg_l - rel_l[:, 1] * rad, rel_l[:, 0] * rad + rel_l[:, 1] * leg_l],
                1,
            )
            * inv_l[:, None]
        )
        right_leg = (
            np.stack(
                [rel_r[:, 0] * leg_r + rel_r[:, 1] * rad, -rel_r[:, 0] * rad + rel_r[:, 1] * leg_r],
                1,
            )
            * inv_r[:, None]
        )
        usual = ~left_only & ~right_only
        left_leg = np.where((usual & ~convex[o1v])[:, None], -unit[o1v], left_leg)
        right_leg = np.where((usual & ~convex[o2v])[:, None], unit[o1v], right_leg)
        # legs never point into the neighbouring edge at a convex vertex
        prev_dir = unit[obstacles.prev[o1v]]
        foreign_l = convex[o1v] & (_det(left_leg, -prev_dir) >= 0)
        left_leg = np.where(foreign_l[:, None], -prev_dir, left_leg)
        foreign_r = convex[o2v] & (_det(right_leg, unit[o2v]) <= 0)
        right_leg = np.where(foreign_r[:, None], unit[o2v], right_leg)
        cut_l = inv_t * (verts[o1v] - pos)
        cut_r = inv_t * (verts[o2v] - pos)
        cut = cut_r - cut_l
        cut2 = np.where(single, 1.0, _dot(cut, cut))
        t = np.where(single, 0.5, _dot(vel - cut_l, cut) / cut2)
        t_l = _dot(vel - cut_l, left_leg)
        t_r = _dot(vel - cut_r, right_leg)
        on_left = live & (((t < 0) & (t_l < 0)) | (single & (t_l < 0) & (t_r < 0)))
        on_right = live & ~on_left & (t > 1) & (t_r < 0)
        for mask, centre in ((on_left, cut_l), (on_right, cut_r)):
            w = vel[mask] - centre[mask]
            unit_w = w / np.maximum(np.linalg.norm(w, axis=1), 1e-300)[:, None]
            out_d[mask] = _perp(unit_w)
            out_p[mask] = centre[mask] + (rad[mask] * inv_t)[:, None] * unit_w
        add |= on_left | on_right
        live &= ~(on_left | on_right)
        inf = np.inf
        far_c = (t < 0) | (t > 1) | single
        dist_c = np.where(
            far_c, inf, _dot(vel - cut_l - t[:, None] * cut, vel - cut_l - t[:, None] * cut)
        )
        pl, pr = cut_l + t_l[:, None] * left_leg, cut_r + t_r[:, None] * right_leg
        dist_l = np.where(t_l < 0, inf, _dot(vel - pl, vel - pl))
        dist_r = np.where(t_r < 0, inf, _dot(vel - pr, vel - pr))
        on_cut = live & (dist_c <= dist_l) & (dist_c <= dist_r)
        on_ll = live & ~on_cut & (dist_l <= dist_r) & ~foreign_l
        on_rl = live & ~on_cut & (dist_l > dist_r) & ~foreign_r
        d_cut = -unit[o1v]
        line_d = np.where(on_cut[:, None], d_cut, np.where(on_ll[:, None], left_leg, -right_leg))
        base = np.where(on_rl[:, None], cut_r, cut_l)
        chosen = on_cut | on_ll | on_rl
        out_d[chosen] = line_d[chosen]
        out_p[chosen] = base[chosen] - (rad * inv_t)[chosen, None] * _perp(line_d[chosen])
        add |= chosen
        lp[:, k], ld[:, k], la[:, k] = out_p, out_d, add
    points[agents], dirs[agents], active[agents] = lp, ld, la
    return points, dirs, active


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
    time_horizon: float,
    obstacle_time_horizon: float,
    obstacles: Obstacles | None = None,
) -> Float:
    """New velocities ``(N, 2)``: for each yielding agent the ORCA optimum (see the module
    docstring); for each non-yielding agent its preferred velocity within its maximum speed."""
    n = len(positions)
    reciprocal = yields & (max_speeds > 0)
    responsibility = np.where(reciprocal[neighbors], 0.5, 1.0)
    ap, ad = agent_lines(
        positions, velocities, radii, neighbors, responsibility, time_horizon=time_horizon, dt=dt
    )
    aa = valid & yields[:, None]
    if obstacles is not None and obstacles.vertex_count:
        op, od, oa = obstacle_lines(
            positions, velocities, radii, max_speeds, obstacles, time_horizon=obstacle_time_horizon
        )
        oa &= yields[:, None]
    else:
        op, od, oa = np.zeros((n, 0, 2)), np.zeros((n, 0, 2)), np.zeros((n, 0), dtype=bool)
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
