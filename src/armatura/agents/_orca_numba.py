"""Compiled ORCA kernels behind :func:`armatura.agents.orca.orca_velocities` and the crowd
step's overlap pass (:func:`armatura.agents.crowd._separate`), for numba (the ``fast`` extra).

They compute what the numpy code computes, in the same order per agent (RVO2's
``Agent::computeNewVelocity``: obstacle lines, agent lines, ``linearProgram2``, the
``linearProgram3`` fallback), one agent per loop iteration instead of one line slot per numpy
call; the numpy path stays the reference the tests compare them against (results agree to
rounding). Imported only when the compiled engine is in force (:mod:`armatura._kernels`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from armatura._kernels._numba import jit, jit_inline, jit_parallel, prange, spans

__all__ = ["orca_parallel", "orca_serial", "separate"]

EPSILON = 1e-5  # as orca_lp.EPSILON (RVO2's RVO_EPSILON)


@jit_inline
def _det(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


@jit
def _lp1(
    px: NDArray[np.float64],
    dx: NDArray[np.float64],
    act: NDArray[np.bool_],
    i: int,
    radius: float,
    ox: float,
    oy: float,
    direction_opt: bool,
    out: NDArray[np.float64],
) -> bool:
    """The optimum on line ``i`` against lines ``0..i-1`` and the disc (orca_lp's LP1)."""
    p0, p1 = px[i, 0], px[i, 1]
    d0, d1 = dx[i, 0], dx[i, 1]
    dot = p0 * d0 + p1 * d1
    disc = dot * dot + radius * radius - (p0 * p0 + p1 * p1)
    ok = disc >= 0.0
    root = math.sqrt(max(disc, 0.0))
    t_left = -dot - root
    t_right = -dot + root
    for j in range(i):
        den = _det(d0, d1, dx[j, 0], dx[j, 1])
        num = _det(dx[j, 0], dx[j, 1], p0 - px[j, 0], p1 - px[j, 1])
        parallel = abs(den) <= EPSILON
        if not act[j]:
            continue
        if parallel:
            if num < 0.0:
                ok = False
            continue
        t = num / den
        if den >= 0.0:
            t_right = min(t_right, t)
        else:
            t_left = max(t_left, t)
    ok = ok and t_left <= t_right
    if direction_opt:
        t = t_right if ox * d0 + oy * d1 > 0.0 else t_left
    else:
        t = min(max(d0 * (ox - p0) + d1 * (oy - p1), t_left), t_right)
    out[0] = p0 + t * d0
    out[1] = p1 + t * d1
    return ok


@jit
def _lp2(
    px: NDArray[np.float64],
    dx: NDArray[np.float64],
    act: NDArray[np.bool_],
    count: int,
    radius: float,
    ox: float,
    oy: float,
    direction_opt: bool,
    result: NDArray[np.float64],
    scratch: NDArray[np.float64],
) -> int:
    """orca_lp.linear_program2 for one agent over its first ``count`` lines; the optimum in
    ``result``; returns the failing line (``count`` when feasible)."""
    if direction_opt:
        result[0] = ox * radius
        result[1] = oy * radius
    else:
        speed2 = ox * ox + oy * oy
        scale = radius / math.sqrt(max(speed2, 1e-300)) if speed2 > radius * radius else 1.0
        result[0] = ox * scale
        result[1] = oy * scale
    for i in range(count):
        if not act[i]:
            continue
        if _det(dx[i, 0], dx[i, 1], px[i, 0] - result[0], px[i, 1] - result[1]) > 0.0:
            if _lp1(px, dx, act, i, radius, ox, oy, direction_opt, scratch):
                result[0] = scratch[0]
                result[1] = scratch[1]
            else:
                return i
    return count


@jit
def _lp3(
    px: NDArray[np.float64],
    dx: NDArray[np.float64],
    act: NDArray[np.bool_],
    count: int,
    hard: int,
    begin: int,
    radius: float,
    result: NDArray[np.float64],
    qp: NDArray[np.float64],
    qd: NDArray[np.float64],
    qa: NDArray[np.bool_],
    scratch: NDArray[np.float64],
    res: NDArray[np.float64],
) -> None:
    """orca_lp.linear_program3 for one agent (``qp``, ``qd``, ``qa``: room for the projected
    lines)."""
    distance = 0.0
    for i in range(begin, count):
        pi0, pi1 = px[i, 0], px[i, 1]
        di0, di1 = dx[i, 0], dx[i, 1]
        violation = _det(di0, di1, pi0 - result[0], pi1 - result[1])
        if not (act[i] and violation > distance):
            continue
        for h in range(hard):
            qp[h, 0], qp[h, 1] = px[h, 0], px[h, 1]
            qd[h, 0], qd[h, 1] = dx[h, 0], dx[h, 1]
            qa[h] = act[h]
        m = hard
        for j in range(hard, i):
            dj0, dj1 = dx[j, 0], dx[j, 1]
            det = _det(di0, di1, dj0, dj1)
            parallel = abs(det) <= EPSILON
            same = parallel and (di0 * dj0 + di1 * dj1 > 0.0)
            along = _det(dj0, dj1, pi0 - px[j, 0], pi1 - px[j, 1]) / (1.0 if parallel else det)
            if parallel:
                qp[m, 0] = 0.5 * (pi0 + px[j, 0])
                qp[m, 1] = 0.5 * (pi1 + px[j, 1])
            else:
                qp[m, 0] = pi0 + along * di0
                qp[m, 1] = pi1 + along * di1
            n0, n1 = dj0 - di0, dj1 - di1
            norm = max(math.sqrt(n0 * n0 + n1 * n1), 1e-300)
            qd[m, 0] = n0 / norm
            qd[m, 1] = n1 / norm
            qa[m] = act[j] and not same
            m += 1
        fail = _lp2(qp, qd, qa, m, radius, -di1, di0, True, res, scratch)
        if fail >= m:  # else floating-point error only: keep the previous result (as RVO2)
            result[0] = res[0]
            result[1] = res[1]
        distance = _det(di0, di1, pi0 - result[0], pi1 - result[1])


@jit
def _agent(
    a: int,
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    radii: NDArray[np.float64],
    max_speeds: NDArray[np.float64],
    yields: NDArray[np.bool_],
    ahead: NDArray[np.bool_],
    preferred: NDArray[np.float64],
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    margins: NDArray[np.float64],
    horizons: NDArray[np.float64],
    dt: float,
    op: NDArray[np.float64],
    od: NDArray[np.float64],
    oa: NDArray[np.bool_],
    px: NDArray[np.float64],
    dx: NDArray[np.float64],
    act: NDArray[np.bool_],
    qp: NDArray[np.float64],
    qd: NDArray[np.float64],
    qa: NDArray[np.bool_],
    scratch: NDArray[np.float64],
    res: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """Agent ``a``'s new velocity into ``out[a]`` (its lines into the work rows given)."""
    hard = op.shape[1]
    k_count = neighbors.shape[1]
    for s in range(hard):
        px[s, 0], px[s, 1] = op[a, s, 0], op[a, s, 1]
        dx[s, 0], dx[s, 1] = od[a, s, 0], od[a, s, 1]
        act[s] = oa[a, s] and yields[a]
    inv_dt = 1.0 / dt
    vx, vy = velocities[a, 0], velocities[a, 1]
    for k in range(k_count):
        j = neighbors[a, k]
        rpx = positions[j, 0] - positions[a, 0]
        rpy = positions[j, 1] - positions[a, 1]
        rvx = vx - velocities[j, 0]
        rvy = vy - velocities[j, 1]
        dist2 = rpx * rpx + rpy * rpy
        r = radii[a] + radii[j] + margins[a, k]
        r2 = r * r
        collide = dist2 <= r2
        inv_t = inv_dt if collide else 1.0 / horizons[a, k]
        wx = rvx - inv_t * rpx
        wy = rvy - inv_t * rpy
        w_len2 = wx * wx + wy * wy
        dot1 = wx * rpx + wy * rpy
        circle = collide or (dot1 < 0.0 and dot1 * dot1 > r2 * w_len2)
        w_len = math.sqrt(w_len2)
        if circle:
            if w_len <= EPSILON * 1e-3:
                angle = 2.399963229728653 * (a + j)
                sign = 1.0 if a > j else (-1.0 if a < j else 0.0)
                ux, uy = math.cos(angle) * sign, math.sin(angle) * sign
                w_len = 0.0
            else:
                ux, uy = wx / w_len, wy / w_len
            dirx, diry = uy, -ux
            push = r * inv_t - w_len
            cx, cy = push * ux, push * uy
        else:
            leg = math.sqrt(max(dist2 - r2, 0.0))
            inv_d2 = 1.0 / max(dist2, 1e-300)
            if _det(rpx, rpy, wx, wy) > 0.0:
                dirx = (rpx * leg - rpy * r) * inv_d2
                diry = (rpx * r + rpy * leg) * inv_d2
            else:
                dirx = -(rpx * leg + rpy * r) * inv_d2
                diry = -(-rpx * r + rpy * leg) * inv_d2
            along = rvx * dirx + rvy * diry
            cx, cy = along * dirx - rvx, along * diry - rvy
        movable = yields[j] and max_speeds[j] > 0.0
        same = ahead[j] == ahead[a]  # half each between movable agents of the same standing
        resp = 0.5 if (movable and same) else 1.0
        row = hard + k
        px[row, 0] = vx + resp * cx
        px[row, 1] = vy + resp * cy
        dx[row, 0], dx[row, 1] = dirx, diry
        act[row] = valid[a, k] and yields[a] and not (ahead[a] and movable and not same)
    count = hard + k_count
    result = out[a]
    fail = _lp2(px, dx, act, count, max_speeds[a], preferred[a, 0], preferred[a, 1], False,
                result, scratch)  # fmt: skip
    if fail < count:
        _lp3(px, dx, act, count, hard, fail, max_speeds[a], result, qp, qd, qa, scratch, res)


@jit
def orca_serial(
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    radii: NDArray[np.float64],
    max_speeds: NDArray[np.float64],
    yields: NDArray[np.bool_],
    ahead: NDArray[np.bool_],
    preferred: NDArray[np.float64],
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    margins: NDArray[np.float64],
    horizons: NDArray[np.float64],
    dt: float,
    op: NDArray[np.float64],
    od: NDArray[np.float64],
    oa: NDArray[np.bool_],
    out: NDArray[np.float64],
    lo: int,
    hi: int,
) -> None:
    """New velocities of agents ``lo..hi-1`` into ``out (N, 2)``, one thread (the work rows
    allocated once for the range)."""
    lines = op.shape[1] + neighbors.shape[1]
    px = np.empty((lines, 2))
    dx = np.empty((lines, 2))
    act = np.empty(lines, dtype=np.bool_)
    qp = np.empty((lines, 2))
    qd = np.empty((lines, 2))
    qa = np.empty(lines, dtype=np.bool_)
    scratch = np.empty(2)
    res = np.empty(2)
    for a in range(lo, hi):
        _agent(a, positions, velocities, radii, max_speeds, yields, ahead, preferred, neighbors,
               valid,
               margins, horizons, dt, op, od, oa, px, dx, act, qp, qd, qa, scratch, res,
               out)  # fmt: skip


@jit_parallel
def orca_parallel(
    positions: NDArray[np.float64],
    velocities: NDArray[np.float64],
    radii: NDArray[np.float64],
    max_speeds: NDArray[np.float64],
    yields: NDArray[np.bool_],
    ahead: NDArray[np.bool_],
    preferred: NDArray[np.float64],
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    margins: NDArray[np.float64],
    horizons: NDArray[np.float64],
    dt: float,
    op: NDArray[np.float64],
    od: NDArray[np.float64],
    oa: NDArray[np.bool_],
    out: NDArray[np.float64],
    threads: int,
) -> None:
    """:func:`orca_serial` on one contiguous range of agents per thread."""
    n = positions.shape[0]
    part = spans(n, threads)
    for t in prange(threads):
        orca_serial(positions, velocities, radii, max_speeds, yields, ahead, preferred, neighbors,
                    valid, margins, horizons, dt, op, od, oa, out, min(n, t * part),
                    min(n, (t + 1) * part))  # fmt: skip


@jit
def separate(
    p: NDArray[np.float64],
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    reach_all: NDArray[np.float64],
    share_all: NDArray[np.float64],
    slack: float,
    tolerance: float,
    iterations: int,
) -> None:
    """The overlap pass of :func:`armatura.agents.crowd._separate` on the directed pairs
    ``rows -> cols`` in place on ``p (N, 2)``: the same Jacobi sweeps, Verlet list and
    sums in pair order (so the same result to rounding)."""
    n = p.shape[0]
    m = rows.shape[0]
    near = np.empty(m, dtype=np.intp)
    count_near = 0
    anchor = p.copy()
    step = np.zeros((n, 2))
    movers = np.zeros(n, dtype=np.intp)
    stale = True
    for _ in range(iterations):
        if stale:
            count_near = 0
            for e in range(m):
                rx = p[rows[e], 0] - p[cols[e], 0]
                ry = p[rows[e], 1] - p[cols[e], 1]
                bound = reach_all[e] + slack
                if rx * rx + ry * ry < bound * bound:
                    near[count_near] = e
                    count_near += 1
            anchor[:, :] = p
            stale = False
        step[:, :] = 0.0
        movers[:] = 0
        hits = 0
        for q in range(count_near):
            e = near[q]
            i, j = rows[e], cols[e]
            rx = p[i, 0] - p[j, 0]
            ry = p[i, 1] - p[j, 1]
            d = math.sqrt(rx * rx + ry * ry)
            tol = tolerance * reach_all[e]
            over = reach_all[e] - d
            if not over > tol:
                continue
            hits += 1
            scale = (over + 2.0 * tol) * share_all[e]
            if d <= 1e-9:
                angle = 2.4 * (i + j)
                sign = 1.0 if i > j else (-1.0 if i < j else 0.0)
                rx, ry = math.cos(angle) * sign, math.sin(angle) * sign
                d = 1.0
            scale /= max(d, 1e-12)
            step[i, 0] += rx * scale
            step[i, 1] += ry * scale
            movers[i] += 1
        if hits == 0:
            break
        moved = 0.0
        for a in range(n):
            gain = 1.5 / max(movers[a], 1)
            p[a, 0] += step[a, 0] * gain
            p[a, 1] += step[a, 1] * gain
            moved = max(moved, abs(p[a, 0] - anchor[a, 0]), abs(p[a, 1] - anchor[a, 1]))
        stale = 2.0 * moved >= slack


@jit_inline
def _insert(
    best_d: NDArray[np.float64], best_i: NDArray[np.intp], count: int, k: int, d2: float, b: int
) -> int:
    """Insert ``(d2, b)`` into the ``count`` sorted nearest so far (at most ``k``)."""
    if count == k and not (d2 < best_d[k - 1] or (d2 == best_d[k - 1] and b < best_i[k - 1])):
        return count
    pos = count if count < k else k - 1
    while pos > 0 and (d2 < best_d[pos - 1] or (d2 == best_d[pos - 1] and b < best_i[pos - 1])):
        if pos < k:
            best_d[pos] = best_d[pos - 1]
            best_i[pos] = best_i[pos - 1]
        pos -= 1
    best_d[pos] = d2
    best_i[pos] = b
    return min(count + 1, k)


@jit
def neighbors(
    p: NDArray[np.float64],
    k: int,
    radius: float,
    out_idx: NDArray[np.intp],
    out_valid: NDArray[np.bool_],
) -> None:
    """The ``k`` nearest other agents within ``radius`` of each agent, sorted by distance
    (ties by index), from a uniform grid searched in rings of cells outward (a ring is left
    unsearched once the ``k``-th distance is below its nearest possible point); padding slots
    get index 0 and ``valid`` False. What :func:`armatura.agents.crowd._neighbors` gets from
    a k-d tree."""
    n = p.shape[0]
    if n == 0 or k == 0:
        return
    lo_x, lo_y, hi_x, hi_y = p[0, 0], p[0, 1], p[0, 0], p[0, 1]
    for a in range(n):
        lo_x, hi_x = min(lo_x, p[a, 0]), max(hi_x, p[a, 0])
        lo_y, hi_y = min(lo_y, p[a, 1]), max(hi_y, p[a, 1])
    span_x, span_y = hi_x - lo_x, hi_y - lo_y
    area = max(span_x * span_y, 1e-9)
    cell = min(max(math.sqrt(area / n), 0.25), radius)  # about one agent a cell
    cell = max(cell, math.sqrt(area / (4.0 * n)))  # at most about 4 cells per agent
    nx = int(span_x / cell) + 1
    ny = int(span_y / cell) + 1
    cell_of = np.empty(n, dtype=np.intp)
    start = np.zeros(nx * ny + 1, dtype=np.intp)
    for a in range(n):
        c = min(int((p[a, 0] - lo_x) / cell), nx - 1) * ny + min(
            int((p[a, 1] - lo_y) / cell), ny - 1
        )
        cell_of[a] = c
        start[c + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.intp)
    for a in range(n):
        order[fill[cell_of[a]]] = a
        fill[cell_of[a]] += 1
    sx = np.empty(n)  # positions in cell order: a cell's agents lie together in memory
    sy = np.empty(n)
    for q in range(n):
        sx[q] = p[order[q], 0]
        sy[q] = p[order[q], 1]
    r2 = radius * radius
    rings = int(radius / cell) + 2
    best_d = np.empty(k)
    best_i = np.empty(k, dtype=np.intp)
    for a in range(n):
        ax, ay = p[a, 0], p[a, 1]
        cx, cy = cell_of[a] // ny, cell_of[a] % ny
        count = 0
        for ring in range(rings + 1):
            near = (ring - 1) * cell  # no point of this ring is closer
            if near > radius or (count == k and best_d[k - 1] <= near * near):
                break
            for gx in range(max(cx - ring, 0), min(cx + ring, nx - 1) + 1):
                edge = gx == cx - ring or gx == cx + ring
                stride = 1 if edge or ring == 0 else 2 * ring
                gy = cy - ring
                while gy <= cy + ring:
                    if 0 <= gy < ny:
                        c = gx * ny + gy
                        for q in range(start[c], start[c + 1]):
                            dx = sx[q] - ax
                            dy = sy[q] - ay
                            d2 = dx * dx + dy * dy
                            if d2 < r2 and (count < k or d2 <= best_d[k - 1]):
                                b = order[q]
                                if b != a:
                                    count = _insert(best_d, best_i, count, k, d2, b)
                    gy += stride
        for s in range(k):
            if s < count:
                out_idx[a, s] = best_i[s]
                out_valid[a, s] = True
            else:
                out_idx[a, s] = 0
                out_valid[a, s] = False


@jit
def separate_neighbors(
    p: NDArray[np.float64],
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    can_move: NDArray[np.bool_],
    radii: NDArray[np.float64],
    tolerance: float,
    iterations: int,
) -> None:
    """:func:`separate` on the directed pairs ``(agent, neighbour)`` of the agents that can
    move, in the order of ``np.nonzero(valid & can_move[:, None])``, in place on ``p``."""
    n, k = neighbors.shape
    m = 0
    for a in range(n):
        if can_move[a]:
            for s in range(k):
                if valid[a, s]:
                    m += 1
    if m == 0 or iterations == 0:
        return
    rows = np.empty(m, dtype=np.intp)
    cols = np.empty(m, dtype=np.intp)
    reach = np.empty(m)
    share = np.empty(m)
    e = 0
    smallest = np.inf
    for a in range(n):
        if can_move[a]:
            for s in range(k):
                if valid[a, s]:
                    j = neighbors[a, s]
                    rows[e], cols[e] = a, j
                    reach[e] = radii[a] + radii[j]
                    share[e] = 0.5 if can_move[j] else 1.0
                    smallest = min(smallest, reach[e])
                    e += 1
    separate(p, rows, cols, reach, share, 0.05 * smallest, tolerance, iterations)
