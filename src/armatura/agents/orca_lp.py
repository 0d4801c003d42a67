"""ORCA's linear programs, vectorized over agents (van den Berg et al. 2011, section 5.2).

Each agent has ``L`` lines (half-planes): a ``point`` and a unit ``direction``; the permitted side
is the left one, ``det(direction, point - v) <= 0`` (:func:`armatura.agents.plane.det`).
Inactive rows pad agents with fewer lines.

- :func:`linear_program2`: the velocity closest to ``optimal`` (or, with ``direction_opt``, the
  point furthest along the unit vector ``optimal``) inside every half-plane and the disc
  ``|v| <= radius``. The incremental randomized-LP scheme of RVO2 (``linearProgram1/2``; de Berg
  et al., *Computational Geometry*, ch. 4) without the shuffle: lines are added one at a time; when
  the current optimum violates line ``i`` the new optimum lies on line ``i`` and is found by a 1-D
  LP against lines ``0..i-1`` and the disc (vectorized over those lines here). It returns the index
  of the first line that made the program infeasible (``L`` when feasible).
- :func:`linear_program3`: the fallback for infeasible programs (dense crowds): the velocity that
  minimizes the largest violation of the agent lines, keeping the first ``hard`` lines (obstacles)
  strict, as RVO2's ``linearProgram3`` (a 3-D LP solved by projecting onto each violated line).

The Python loops run over line indices only; every iteration processes all agents together.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.agents import plane

__all__ = ["EPSILON", "linear_program2", "linear_program3"]

EPSILON = 1e-5  # as RVO2's RVO_EPSILON


def _linear_program1(
    points: Float,
    directions: Float,
    active: NDArray[np.bool_],
    radius: Float,
    optimal: Float,
    direction_opt: bool,
) -> tuple[NDArray[np.bool_], Float]:
    """Optimum on the last line of ``points (M, i + 1, 2)`` subject to the earlier active lines
    and the disc; ``(ok (M,), result (M, 2))``."""
    p, d = points[:, -1], directions[:, -1]
    dot = plane.dot(p, d)
    disc = dot * dot + radius * radius - plane.dot(p, p)
    ok = disc >= 0.0
    root = np.sqrt(np.maximum(disc, 0.0))
    t_left, t_right = -dot - root, -dot + root
    if points.shape[1] > 1:
        pj, dj = points[:, :-1], directions[:, :-1]
        den = plane.det(d[:, None, :], dj)
        num = plane.det(dj, p[:, None, :] - pj)
        parallel = np.abs(den) <= EPSILON
        ok &= ~np.any(active & parallel & (num < 0.0), axis=1)
        t = num / np.where(parallel, 1.0, den)
        bound = active & ~parallel
        t_right = np.minimum(t_right, np.min(np.where(bound & (den >= 0), t, np.inf), axis=1))
        t_left = np.maximum(t_left, np.max(np.where(bound & (den < 0), t, -np.inf), axis=1))
        ok &= t_left <= t_right
    if direction_opt:
        t = np.where(plane.dot(optimal, d) > 0, t_right, t_left)
    else:
        t = np.minimum(np.maximum(plane.dot(d, optimal - p), t_left), t_right)
    return ok, p + t[:, None] * d


def linear_program2(
    points: Float,
    directions: Float,
    active: NDArray[np.bool_],
    radius: Float,
    optimal: Float,
    *,
    direction_opt: bool = False,
) -> tuple[Float, NDArray[np.intp]]:
    """Solve the 2-D LP for every agent: ``(result (M, 2), fail (M,))``; ``fail == L`` where the
    program is feasible, else the line at which it failed (``result`` is then the optimum of the
    lines before it)."""
    m, n_lines = active.shape
    if direction_opt:
        result = optimal * radius[:, None]
    else:
        speed2 = plane.dot(optimal, optimal)
        scale = np.where(
            speed2 > radius * radius, radius / np.sqrt(np.maximum(speed2, 1e-300)), 1.0
        )
        result = optimal * scale[:, None]
    fail = np.full(m, n_lines, dtype=np.intp)
    running = np.ones(m, dtype=bool)
    for i in range(n_lines):
        violated = (
            running & active[:, i] & (plane.det(directions[:, i], points[:, i] - result) > 0.0)
        )
        idx = np.flatnonzero(violated)
        if idx.size == 0:
            continue
        ok, res = _linear_program1(
            points[idx, : i + 1],
            directions[idx, : i + 1],
            active[idx, :i],
            radius[idx],
            optimal[idx],
            direction_opt,
        )
        result[idx[ok]] = res[ok]
        bad = idx[~ok]
        fail[bad] = i
        running[bad] = False
    return result, fail


def linear_program3(
    points: Float,
    directions: Float,
    active: NDArray[np.bool_],
    hard: int,
    begin: NDArray[np.intp],
    radius: Float,
    result: Float,
) -> Float:
    """Minimize the largest violation of lines ``hard..L-1`` keeping lines ``0..hard-1`` and the
    disc strict, starting from ``result`` (the partial optimum of :func:`linear_program2`) at line
    ``begin`` per agent. Returns the new ``(M, 2)`` velocities."""
    result = result.copy()
    m, n_lines = active.shape
    distance = np.zeros(m)
    for i in range(n_lines):
        if not np.any(begin <= i):
            continue
        violation = plane.det(directions[:, i], points[:, i] - result)
        idx = np.flatnonzero((begin <= i) & active[:, i] & (violation > distance))
        if idx.size == 0:
            continue
        pi, di = points[idx, i], directions[idx, i]
        pj, dj = points[idx, hard:i], directions[idx, hard:i]
        det = plane.det(di[:, None, :], dj)
        parallel = np.abs(det) <= EPSILON
        same = parallel & (plane.dot(di[:, None, :], dj) > 0.0)
        along = plane.det(dj, pi[:, None, :] - pj) / np.where(parallel, 1.0, det)
        new_p = np.where(
            parallel[..., None],
            0.5 * (pi[:, None, :] + pj),
            pi[:, None, :] + along[..., None] * di[:, None, :],
        )
        new_d = dj - di[:, None, :]
        norm = np.sqrt(plane.dot(new_d, new_d))
        new_d = new_d / np.maximum(norm, 1e-300)[..., None]
        new_active = active[idx, hard:i] & ~same
        proj_p = np.concatenate([points[idx, :hard], new_p], axis=1)
        proj_d = np.concatenate([directions[idx, :hard], new_d], axis=1)
        proj_a = np.concatenate([active[idx, :hard], new_active], axis=1)
        optimal = np.stack([-di[:, 1], di[:, 0]], axis=1)
        res, fail = linear_program2(
            proj_p, proj_d, proj_a, radius[idx], optimal, direction_opt=True
        )
        # a failure here is floating-point error only: keep the previous result (as RVO2)
        good = fail >= proj_a.shape[1]
        result[idx[good]] = res[good]
        distance[idx] = plane.det(di, pi - result[idx])
    return result
