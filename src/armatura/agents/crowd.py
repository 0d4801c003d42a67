"""Crowd state and the simulation step: ``state = step(state, dt, params)``.

A crowd is N disc-shaped agents on the ground plane. Every 2-D vector is ``(x, z)`` in meters
(the world's +Y is up and implicit), every per-agent quantity is an array whose first axis is the
agent, and every operation is vectorized over that axis.

One step (as in RVO2, van den Berg et al.'s reference library for ORCA):

1. preferred velocities: toward each goal at the agent's preferred speed, easing to a stop
   inside ``slowing_distance`` and zero within ``arrival_distance`` (the caller may pass its own);
2. neighbours: the ``max_neighbors`` nearest agents within ``neighbor_distance``, from a
   :class:`scipy.spatial.cKDTree` (so the step costs O(N log N));
3. ORCA (:mod:`armatura.agents.orca`): the velocity closest to the preferred one that avoids every
   neighbour for ``time_horizon`` seconds and every obstacle for ``obstacle_time_horizon``;
4. explicit Euler: ``positions += velocities * dt``, ``time += dt``.

Non-yielding agents (``yields=False``, the player) take no responsibility: they move with their
preferred velocity, ignoring everyone, and yielding agents facing them avoid them alone. An agent
that cannot move (``max_speeds == 0``, e.g. a standing agent made with ``preferred_speed=0``) is
treated the same way by its neighbours: they take the full responsibility for avoiding it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial import cKDTree

from armatura._checks import Float, positive
from armatura.agents.obstacles import Obstacles
from armatura.agents.orca import compiled, orca_velocities
from armatura.agents.personal_space import Spaces, pair_horizons, pair_margins
from armatura.errors import ValidationError

__all__ = ["SEPARATION_TOLERANCE", "CrowdParams", "CrowdState", "preferred_velocities", "step"]

#: the overlap pass stops once no pair overlaps by more than this share of its radius sum
#: (pairs it moves end this far apart). 2e-3 rather than 1e-4: bodies resolved to the last
#: 0.01 % pack into a rigid jam that ORCA cannot slide apart (circle-1000 at 0.1 s: the last
#: arrival at 532 s with 1e-4, 313 s with 2e-3; measured)
SEPARATION_TOLERANCE = 2e-3


def _array(value: ArrayLike, name: str, shape: tuple[int, ...], dtype: type = np.float64) -> Float:
    try:
        arr: NDArray = np.array(value, dtype=dtype, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected an array of numbers, got {value!r}") from exc
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    if dtype is np.float64 and not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite values, got NaN or infinity")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class CrowdState:
    """N agents: ``positions``, ``velocities``, ``goals`` ``(N, 2)`` as (x, z) in meters (m/s);
    ``radii``, ``preferred_speeds``, ``max_speeds`` ``(N,)``; ``yields (N,)`` bool (False: the
    agent never yields, like the player); ``time`` in seconds.

    Arrays are copied and made read-only; change a state with :func:`dataclasses.replace`.
    """

    positions: Float
    velocities: Float
    radii: Float
    preferred_speeds: Float
    max_speeds: Float
    goals: Float
    yields: NDArray[np.bool_]
    time: float = 0.0

    def __post_init__(self) -> None:
        p = np.asarray(self.positions)
        if p.ndim != 2 or p.shape[-1] != 2:
            raise ValidationError(f"positions: expected shape (N, 2), got {p.shape}")
        n = p.shape[0]
        set_ = object.__setattr__
        set_(self, "positions", _array(p, "positions", (n, 2)))
        set_(self, "velocities", _array(self.velocities, "velocities", (n, 2)))
        set_(self, "goals", _array(self.goals, "goals", (n, 2)))
        for name in ("radii", "preferred_speeds", "max_speeds"):
            arr = _array(getattr(self, name), name, (n,))
            ok = arr > 0 if name == "radii" else arr >= 0
            if not np.all(ok):
                bad = arr[~ok][0]
                want = "> 0" if name == "radii" else ">= 0"
                raise ValidationError(f"{name}: expected values {want}, got {bad}")
            set_(self, name, arr)
        y = np.asarray(self.yields)
        if y.shape != (n,) or y.dtype != np.bool_:
            raise ValidationError(
                f"yields: expected a bool array of shape {(n,)}, got {y.dtype} {y.shape}"
            )
        set_(self, "yields", _array(y, "yields", (n,), np.bool_))
        try:
            t = float(self.time)
        except (TypeError, ValueError) as exc:
            raise ValidationError(f"time: expected a number, got {self.time!r}") from exc
        if not np.isfinite(t):
            raise ValidationError(f"time: expected a finite number, got {t}")
        set_(self, "time", t)

    @property
    def count(self) -> int:
        """The number of agents N."""
        return int(self.positions.shape[0])

    @classmethod
    def create(
        cls,
        positions: ArrayLike,
        goals: ArrayLike,
        *,
        radius: ArrayLike = 0.25,
        preferred_speed: ArrayLike = 1.3,
        max_speed: ArrayLike | None = None,
        yields: ArrayLike = True,
    ) -> CrowdState:
        """Agents at rest at ``positions (N, 2)`` heading for ``goals (N, 2)``; scalars or
        ``(N,)`` arrays for the rest. ``max_speed`` defaults to 1.5 x the preferred speed."""
        p = np.asarray(positions, dtype=np.float64)
        if p.ndim != 2 or p.shape[-1] != 2:
            raise ValidationError(f"positions: expected shape (N, 2), got {p.shape}")
        n = p.shape[0]

        def per_agent(value: ArrayLike, name: str, dtype: type = np.float64) -> NDArray:
            arr: NDArray = np.asarray(value, dtype=dtype)
            try:
                return np.broadcast_to(arr, (n,))
            except ValueError as exc:
                raise ValidationError(
                    f"{name}: expected a scalar or shape ({n},), got {arr.shape}"
                ) from exc

        pref = per_agent(preferred_speed, "preferred_speed")
        top = 1.5 * pref if max_speed is None else per_agent(max_speed, "max_speed")
        return cls(
            positions=p,
            velocities=np.zeros((n, 2)),
            radii=per_agent(radius, "radius"),
            preferred_speeds=pref,
            max_speeds=top,
            goals=goals,  # type: ignore[arg-type]
            yields=per_agent(yields, "yields", np.bool_),
        )


@dataclass(frozen=True, slots=True)
class CrowdParams:
    """Simulation parameters (RVO2's names): neighbours within ``neighbor_distance`` meters, at
    most ``max_neighbors`` of them; avoid agents ``time_horizon`` seconds ahead and obstacles
    ``obstacle_time_horizon`` seconds ahead; stop within ``arrival_distance`` of the goal, slowing
    down linearly inside ``slowing_distance``. ``separation_iterations`` caps the sweeps of the
    overlap pass (0: none, plain RVO2); a step stops sweeping as soon as no pair overlaps by
    more than :data:`SEPARATION_TOLERANCE`, which takes a few sweeps outside dense jams."""

    neighbor_distance: float = 5.0
    max_neighbors: int = 10
    time_horizon: float = 2.0
    obstacle_time_horizon: float = 1.0
    arrival_distance: float = 0.05
    slowing_distance: float = 0.5
    separation_iterations: int = 1000

    def __post_init__(self) -> None:
        for name in (
            "neighbor_distance",
            "time_horizon",
            "obstacle_time_horizon",
            "arrival_distance",
            "slowing_distance",
        ):
            positive(getattr(self, name), name)
        for name in ("max_neighbors", "separation_iterations"):
            k = getattr(self, name)
            if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 0:
                raise ValidationError(f"{name}: expected an integer >= 0, got {k!r}")


def _goal_velocities(positions: Float, goals: Float, speeds: Float, params: CrowdParams) -> Float:
    offset = goals - positions
    dist = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    speed = speeds * np.clip(dist / params.slowing_distance, 0.0, 1.0)
    speed = np.where(dist <= params.arrival_distance, 0.0, speed)
    return offset * (speed / np.maximum(dist, 1e-12))[:, None]


def preferred_velocities(state: CrowdState, *, params: CrowdParams | None = None) -> Float:
    """``(N, 2)``: toward each goal at the preferred speed, slowing linearly within
    ``params.slowing_distance`` and zero within ``params.arrival_distance`` of the goal."""
    params = CrowdParams() if params is None else params
    return _goal_velocities(state.positions, state.goals, state.preferred_speeds, params)


def _neighbors(
    state: CrowdState, params: CrowdParams
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """Indices ``(N, K)`` of each agent's nearest others within range, sorted by distance, and
    which of them are real (the rest is padding)."""
    n, k = state.count, params.max_neighbors
    if n < 2 or k == 0:
        return np.zeros((n, 0), dtype=np.intp), np.zeros((n, 0), dtype=bool)
    kq = min(k + 1, n)
    kernel = compiled(n)
    if kernel is not None:  # a uniform grid, compiled (armatura.agents._orca_numba)
        slots = min(k, kq)
        idx = np.empty((n, slots), dtype=np.intp)
        found = np.empty((n, slots), dtype=bool)
        kernel.neighbors(np.ascontiguousarray(state.positions), slots,
                         float(params.neighbor_distance), idx, found)  # fmt: skip
        return idx, found
    tree = cKDTree(state.positions)
    dist, idx = tree.query(state.positions, k=kq, distance_upper_bound=params.neighbor_distance)
    idx = idx.reshape(n, kq)
    valid = np.isfinite(dist.reshape(n, kq)) & (idx != np.arange(n)[:, None])
    # real neighbours first (stable: keeps the distance order), then at most k of them
    order = np.argsort(~valid, axis=1, kind="stable")[:, : min(k, kq)]
    idx = np.take_along_axis(idx, order, axis=1)
    valid = np.take_along_axis(valid, order, axis=1)
    return np.where(valid, idx, 0), valid


def _separate(
    positions: Float,
    state: CrowdState,
    neighbors: NDArray[np.intp],
    valid: NDArray[np.bool_],
    iterations: int,
    pinned: NDArray[np.bool_] | None = None,
) -> Float:
    """Remove the overlap ORCA leaves where its programs are infeasible (dense jams): Jacobi
    iterations of position-based distance constraints over the neighbour pairs (Mueller et al.,
    "Position based dynamics", 2007; Weiss et al., "Position-based multi-agent dynamics", 2017),
    over-relaxed by 1.5. Agents that do not yield or cannot move have zero weight: the others are
    pushed off them by the whole overlap; so do ``pinned`` agents (those pressed against a wall).

    The iterations run over a flat list of the directed pairs ``(agent, neighbour)`` that are
    within ``slack`` of touching (a Verlet list: rebuilt once some agent has moved ``slack / 2``,
    so no pair outside it can touch before then), the sums per agent by ``np.bincount``. They
    stop once no pair overlaps by more than :data:`SEPARATION_TOLERANCE` of its radius sum, or
    after ``iterations`` sweeps."""
    n = len(positions)
    can_move = state.yields & (state.max_speeds > 0)
    if pinned is not None:
        can_move = can_move & ~pinned
    p = positions.copy()
    kernel = compiled(n)
    if kernel is not None:  # the same sweeps, compiled (armatura.agents._orca_numba)
        kernel.separate_neighbors(p, np.ascontiguousarray(neighbors, dtype=np.intp),
                                  np.ascontiguousarray(valid), np.ascontiguousarray(can_move),
                                  np.ascontiguousarray(state.radii), SEPARATION_TOLERANCE,
                                  int(iterations))  # fmt: skip
        return p
    rows, slots = np.nonzero(valid & can_move[:, None])
    if rows.size == 0 or iterations == 0:
        return p
    cols = neighbors[rows, slots]
    share_all = np.where(can_move[cols], 0.5, 1.0)
    reach_all = state.radii[rows] + state.radii[cols]
    slack = 0.05 * float(np.min(reach_all))
    ci = cj = np.zeros(0, dtype=np.intp)
    reach = share = tol = np.zeros(0)
    anchor = p
    stale = True
    for _ in range(iterations):
        if stale:
            rel = p[rows] - p[cols]
            near = np.flatnonzero(np.einsum("nc,nc->n", rel, rel) < (reach_all + slack) ** 2)
            ci, cj = rows[near], cols[near]
            reach, share = reach_all[near], share_all[near]
            tol = SEPARATION_TOLERANCE * reach
            anchor = p.copy()
            stale = False
        rel = p[ci] - p[cj]  # from the neighbour to the agent
        dist = np.sqrt(np.einsum("nc,nc->n", rel, rel))
        over = reach - dist
        hit = np.flatnonzero(over > tol)
        if hit.size == 0:
            break
        mover, d = ci[hit], dist[hit]
        scale = (over[hit] + 2.0 * tol[hit]) * share[hit]
        away = rel[hit]
        coincident = d <= 1e-9
        if np.any(coincident):
            # a direction antisymmetric in (agent, neighbour), so the two take opposite sides
            a, b = mover[coincident], cj[hit[coincident]]
            angle = 2.4 * (a + b)
            away[coincident] = (
                np.stack([np.cos(angle), np.sin(angle)], axis=-1) * np.sign(a - b)[:, None]
            )
            d = np.where(coincident, 1.0, d)
        scale /= np.maximum(d, 1e-12)
        gain = 1.5 / np.maximum(np.bincount(mover, minlength=n), 1)
        p[:, 0] += np.bincount(mover, weights=away[:, 0] * scale, minlength=n) * gain
        p[:, 1] += np.bincount(mover, weights=away[:, 1] * scale, minlength=n) * gain
        stale = 2.0 * float(np.max(np.abs(p - anchor))) >= slack
    return p


def step(
    state: CrowdState,
    dt: float,
    params: CrowdParams | None = None,
    *,
    preferred: ArrayLike | None = None,
    obstacles: Obstacles | None = None,
    spaces: Spaces | None = None,
    right_of_way: ArrayLike | None = None,
) -> CrowdState:
    """Advance the crowd by ``dt`` seconds (see the module docstring).

    ``spaces`` are personal spaces ORCA keeps between the agents where there is room, and the
    longer time horizons they ask for (:mod:`armatura.agents.personal_space`).

    ``right_of_way (N,)`` bool: agents the others make way for this step. They do not avoid
    the moving agents without it (those take the whole of each such pair's avoidance, as for
    a non-yielding agent), but unlike a non-yielding agent they avoid each other (half each),
    the non-yielding and standing agents (the player), keep clear of the obstacles and are
    pushed apart from the others in the overlap pass like everyone (so they cannot walk
    through a wall or stand inside a neighbour).

    ``preferred (N, 2)`` overrides the preferred velocities. With ``obstacles``, a goal inside an
    obstacle is replaced by the nearest free point (the agent stops there), and an agent that
    starts inside an obstacle heads for the nearest free point at full speed (it is pushed out).
    """
    params = CrowdParams() if params is None else params
    positive(dt, "dt")
    if obstacles is not None and not isinstance(obstacles, Obstacles):
        raise ValidationError(f"obstacles: expected Obstacles, got {type(obstacles).__name__}")
    n = state.count
    if preferred is None:
        goals = state.goals
        if obstacles is not None and obstacles.vertex_count:
            goals = obstacles.nearest_free(goals, clearance=state.radii)
        v_pref = _goal_velocities(state.positions, goals, state.preferred_speeds, params)
        # never overshoot the goal within one step
        dist = np.linalg.norm(goals - state.positions, axis=1)
        speed = np.linalg.norm(v_pref, axis=1)
        v_pref = v_pref * np.minimum(1.0, dist / np.maximum(speed * dt, 1e-12))[:, None]
    else:
        v_pref = _array(preferred, "preferred", (n, 2))
    if obstacles is not None and obstacles.vertex_count:
        inside = obstacles.contains(state.positions) & state.yields
        if np.any(inside):
            out = obstacles.nearest_free(state.positions[inside], clearance=state.radii[inside])
            off = out - state.positions[inside]
            length = np.maximum(np.linalg.norm(off, axis=1), 1e-12)
            speed = np.minimum(state.max_speeds[inside], length / dt)
            v_pref = v_pref.copy()
            v_pref[inside] = off * (speed / length)[:, None]
    if spaces is not None and not isinstance(spaces, Spaces):
        raise ValidationError(f"spaces: expected Spaces, got {type(spaces).__name__}")
    ahead: NDArray[np.bool_] | None = None
    if right_of_way is not None:
        ahead = np.asarray(_array(right_of_way, "right_of_way", (n,), np.bool_), dtype=bool)
    neighbors, valid = _neighbors(state, params)
    margins = None
    horizon: float | Float = params.time_horizon
    if spaces is not None:
        margins = pair_margins(state.positions, state.velocities, state.radii, neighbors, spaces)
        horizon = pair_horizons(neighbors, spaces, params.time_horizon)
    velocities = orca_velocities(
        state.positions,
        state.velocities,
        state.radii,
        state.max_speeds,
        state.yields,
        v_pref,
        neighbors,
        valid,
        dt=float(dt),
        time_horizon=horizon,
        obstacle_time_horizon=params.obstacle_time_horizon,
        obstacles=obstacles,
        margins=margins,
        right_of_way=ahead,
    )
    positions = state.positions + velocities * dt
    if params.separation_iterations:
        positions = _separate(positions, state, neighbors, valid, params.separation_iterations)
        if obstacles is not None and obstacles.vertex_count:
            free = ~obstacles.contains(state.positions) & state.yields & (state.max_speeds > 0)
            if np.any(free):
                positions[free] = obstacles.nearest_free(
                    positions[free], clearance=state.radii[free]
                )
                # agents the walls pushed back into a neighbour stay put; the neighbour moves
                _, gap, _ = obstacles.nearest(positions)
                pinned = gap < state.radii + 1e-3
                if np.any(pinned):
                    positions = _separate(
                        positions, state, neighbors, valid, params.separation_iterations, pinned
                    )
                    positions[free] = obstacles.nearest_free(
                        positions[free], clearance=state.radii[free]
                    )
        velocities = (positions - state.positions) / dt
    return CrowdState(
        positions=positions,
        velocities=velocities,
        radii=state.radii,
        preferred_speeds=state.preferred_speeds,
        max_speeds=state.max_speeds,
        goals=state.goals,
        yields=state.yields,
        time=state.time + float(dt),
    )
