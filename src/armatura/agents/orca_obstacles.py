"""ORCA lines of static obstacle edges (RVO2's ``Agent::computeNewVelocity``), vectorized over
agents; used by :func:`armatura.agents.orca.orca_velocities` (see :mod:`armatura.agents.orca`
for the model).

Per agent the edges in reach that face it are taken nearest first, one slot at a time for all
agents together, in the steps of RVO2: skip an edge already covered by an earlier obstacle line;
a touching edge or convex vertex gives a line through the origin; otherwise the legs of the
velocity obstacle (one vertex for an oblique view; the neighbouring edge at a convex vertex)
and the projection of the velocity onto the truncated cone (cut-off circles, legs, cut-off
line). Lines are ``point`` + unit ``direction`` with the permitted side on the left.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from armatura._checks import Float
from armatura.agents import plane
from armatura.agents.obstacles import Obstacles
from armatura.agents.orca_lp import EPSILON

__all__ = ["obstacle_lines"]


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
    s = np.clip(plane.dot(rel, d) / (lengths * lengths), 0.0, 1.0)
    off = rel - s[..., None] * d
    dist2 = plane.dot(off, off)
    facing = plane.det(a - p, b - a) < 0  # RVO2: agent strictly on the right (free) side
    ok = facing & (dist2 < (reach[agents] ** 2)[:, None])
    slots = int(np.max(np.sum(ok, axis=1)))
    order = np.argsort(np.where(ok, dist2, np.inf), axis=1, kind="stable")[:, :slots]
    return agents, order, np.take_along_axis(ok, order, axis=1)


class _Edge(NamedTuple):
    """One candidate slot of every near agent: the edge's vertices ``o1 -> o2`` and the
    vectors to them, the distances squared to the vertices and the edge's line, and where
    along the edge the agent's closest point lies (``s``)."""

    o1: NDArray[np.intp]
    o2: NDArray[np.intp]
    rel1: Float
    rel2: Float
    d1: Float
    d2: Float
    s: Float
    dline: Float


def _edge(obstacles: Obstacles, o1: NDArray[np.intp], pos: Float) -> _Edge:
    verts = obstacles.vertices
    o2 = obstacles.next[o1]
    rel1 = verts[o1] - pos
    rel2 = verts[o2] - pos
    vec = verts[o2] - verts[o1]
    s = plane.dot(-rel1, vec) / plane.dot(vec, vec)
    dline = plane.dot(-rel1 - s[:, None] * vec, -rel1 - s[:, None] * vec)
    return _Edge(o1, o2, rel1, rel2, plane.dot(rel1, rel1), plane.dot(rel2, rel2), s, dline)


def _covered(
    e: _Edge, lp: Float, ld: Float, la: NDArray[np.bool_], rad: Float, inv_t: float
) -> NDArray[np.bool_]:
    """Slots whose edge is already covered by an earlier obstacle line (both vertices on
    its far side by the agent's radius): RVO2 skips them."""
    c1 = plane.det(inv_t * e.rel1[:, None, :] - lp, ld) - (inv_t * rad)[:, None] >= -EPSILON
    c2 = plane.det(inv_t * e.rel2[:, None, :] - lp, ld) - (inv_t * rad)[:, None] >= -EPSILON
    return np.asarray(np.any(la & c1 & c2, axis=1))


def _collisions(
    e: _Edge,
    obstacles: Obstacles,
    live: NDArray[np.bool_],
    r2: Float,
    out_d: Float,
    add: NDArray[np.bool_],
) -> NDArray[np.bool_]:
    """Agents touching the edge or a convex vertex get a line through the origin (written
    into ``out_d`` / ``add``); returns the colliding slots (handled)."""
    unit, convex = obstacles.unit_directions, obstacles.convex
    hit1 = live & (e.s < 0) & (e.d1 <= r2)
    hit2 = live & ~hit1 & (e.s > 1) & (e.d2 <= r2)
    hit_e = live & ~hit1 & ~hit2 & (e.s >= 0) & (e.s < 1) & (e.dline <= r2)
    m = hit1 & convex[e.o1]
    out_d[m] = -plane.perp(e.rel1[m]) / np.sqrt(e.d1[m])[:, None]
    add |= m
    m = hit2 & convex[e.o2] & (plane.det(e.rel2, unit[e.o2]) >= 0)
    out_d[m] = -plane.perp(e.rel2[m]) / np.sqrt(e.d2[m])[:, None]
    add |= m
    out_d[hit_e] = -unit[e.o1[hit_e]]
    add |= hit_e
    return hit1 | hit2 | hit_e


class _Legs(NamedTuple):
    """The velocity obstacle's sides: the vertices defining its left and right legs (one
    vertex for an oblique view: ``single``), the leg directions, and which legs were
    replaced by the neighbouring edge at a convex vertex (``foreign_*``: no line)."""

    o1v: NDArray[np.intp]
    o2v: NDArray[np.intp]
    single: NDArray[np.bool_]
    left: Float
    right: Float
    foreign_l: NDArray[np.bool_]
    foreign_r: NDArray[np.bool_]


def _legs(
    e: _Edge, obstacles: Obstacles, live: NDArray[np.bool_], pos: Float, rad: Float, r2: Float
) -> tuple[_Legs, NDArray[np.bool_]]:
    """The legs; oblique views where one vertex defines the velocity obstacle (at a concave
    one no line: the neighbouring edge takes care of it). Returns the legs and ``live``."""
    verts, unit, convex = obstacles.vertices, obstacles.unit_directions, obstacles.convex
    o1, o2 = e.o1, e.o2
    left_only = (e.s < 0) & (e.dline <= r2)
    right_only = ~left_only & (e.s > 1) & (e.dline <= r2)
    live = live & ~(left_only & ~convex[o1]) & ~(right_only & ~convex[o2])
    o1v = np.where(right_only, o2, o1)
    o2v = np.where(left_only, o1, o2)
    single = o1v == o2v
    rel_l = verts[o1v] - pos
    rel_r = verts[o2v] - pos
    dl2, dr2 = plane.dot(rel_l, rel_l), plane.dot(rel_r, rel_r)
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
    foreign_l = convex[o1v] & (plane.det(left_leg, -prev_dir) >= 0)
    left_leg = np.where(foreign_l[:, None], -prev_dir, left_leg)
    foreign_r = convex[o2v] & (plane.det(right_leg, unit[o2v]) <= 0)
    right_leg = np.where(foreign_r[:, None], unit[o2v], right_leg)
    return _Legs(o1v, o2v, single, left_leg, right_leg, foreign_l, foreign_r), live


def _project(
    legs: _Legs,
    obstacles: Obstacles,
    live: NDArray[np.bool_],
    pos: Float,
    vel: Float,
    rad: Float,
    inv_t: float,
    out_p: Float,
    out_d: Float,
    add: NDArray[np.bool_],
) -> None:
    """Project the velocity onto the truncated cone: the cut-off circles, then the nearest
    of the cut-off line and the two legs (foreign legs add no line); into ``out_*``."""
    verts, unit = obstacles.vertices, obstacles.unit_directions
    left_leg, right_leg, single = legs.left, legs.right, legs.single
    cut_l = inv_t * (verts[legs.o1v] - pos)
    cut_r = inv_t * (verts[legs.o2v] - pos)
    cut = cut_r - cut_l
    cut2 = np.where(single, 1.0, plane.dot(cut, cut))
    t = np.where(single, 0.5, plane.dot(vel - cut_l, cut) / cut2)
    t_l = plane.dot(vel - cut_l, left_leg)
    t_r = plane.dot(vel - cut_r, right_leg)
    on_left = live & (((t < 0) & (t_l < 0)) | (single & (t_l < 0) & (t_r < 0)))
    on_right = live & ~on_left & (t > 1) & (t_r < 0)
    for mask, centre in ((on_left, cut_l), (on_right, cut_r)):
        w = vel[mask] - centre[mask]
        unit_w = w / np.maximum(np.linalg.norm(w, axis=1), 1e-300)[:, None]
        out_d[mask] = plane.perp(unit_w)
        out_p[mask] = centre[mask] + (rad[mask] * inv_t)[:, None] * unit_w
    add |= on_left | on_right
    live = live & ~(on_left | on_right)
    inf = np.inf
    far_c = (t < 0) | (t > 1) | single
    dist_c = np.where(
        far_c, inf, plane.dot(vel - cut_l - t[:, None] * cut, vel - cut_l - t[:, None] * cut)
    )
    pl, pr = cut_l + t_l[:, None] * left_leg, cut_r + t_r[:, None] * right_leg
    dist_l = np.where(t_l < 0, inf, plane.dot(vel - pl, vel - pl))
    dist_r = np.where(t_r < 0, inf, plane.dot(vel - pr, vel - pr))
    on_cut = live & (dist_c <= dist_l) & (dist_c <= dist_r)
    on_ll = live & ~on_cut & (dist_l <= dist_r) & ~legs.foreign_l
    on_rl = live & ~on_cut & (dist_l > dist_r) & ~legs.foreign_r
    d_cut = -unit[legs.o1v]
    line_d = np.where(on_cut[:, None], d_cut, np.where(on_ll[:, None], left_leg, -right_leg))
    base = np.where(on_rl[:, None], cut_r, cut_l)
    chosen = on_cut | on_ll | on_rl
    out_d[chosen] = line_d[chosen]
    out_p[chosen] = base[chosen] - (rad * inv_t)[chosen, None] * plane.perp(line_d[chosen])
    add |= chosen


def obstacle_lines(
    positions: Float,
    velocities: Float,
    radii: Float,
    max_speeds: Float,
    obstacles: Obstacles,
    *,
    time_horizon: float,
) -> tuple[Float, Float, NDArray[np.bool_]]:
    """RVO2's obstacle ORCA lines ``(points (N, S, 2), directions (N, S, 2), active (N, S))``.

    Per candidate slot (edges by distance, all near agents at once), the steps of the module
    docstring: skip edges already covered, collisions, legs, the projection on the cone.
    """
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
    lp = np.zeros((len(agents), s_count, 2))
    ld = np.zeros((len(agents), s_count, 2))
    la = np.zeros((len(agents), s_count), dtype=bool)
    for k in range(s_count):
        e = _edge(obstacles, edges[:, k], pos)
        live = real[:, k].copy()
        if k:
            live &= ~_covered(e, lp[:, :k], ld[:, :k], la[:, :k], rad, inv_t)
        out_p = np.zeros((len(agents), 2))
        out_d = np.zeros((len(agents), 2))
        add = np.zeros(len(agents), dtype=bool)
        live &= ~_collisions(e, obstacles, live, r2, out_d, add)
        legs, live = _legs(e, obstacles, live, pos, rad, r2)
        _project(legs, obstacles, live, pos, vel, rad, inv_t, out_p, out_d, add)
        lp[:, k], ld[:, k], la[:, k] = out_p, out_d, add
    points[agents], dirs[agents], active[agents] = lp, ld, la
    return points, dirs, active
