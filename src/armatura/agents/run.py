"""Run a :class:`~armatura.agents.scenarios.Scenario`: the crowd stepped over time.

Per step (``dt``), in order: the player (a non-yielding agent, the last one) is moved to its
tracked position; behaviours (when the scenario has them) choose goals and speed scales; goals
turn into waypoints on the walkable area's paths (when it has one) so ORCA only handles the
local part; preferred velocities toward the current goals; :func:`armatura.agents.crowd.step`
(ORCA with the obstacles); the new state is recorded. The loop runs over time steps; every step
is vectorized over agents.

:func:`run` returns a :class:`CrowdRun` of the recorded trajectories plus what the scenario
asked for: the time each agent first reached its goal, and the separations
(:func:`separations`: the deepest overlap between any two agents and between any agent and the
player, as a fraction of their radius sum, and the closest surface distance).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial import cKDTree

from armatura._checks import Float
from armatura.agents.behaviour import BehaviourState, behaviour_step
from armatura.agents.behaviour_model import BehaviourMachine, load_behaviours
from armatura.agents.crowd import CrowdState, preferred_velocities, step
from armatura.agents.make_way import make_way_velocities
from armatura.agents.manners import Manners
from armatura.agents.navigation import Walkable, Waypoints, follow
from armatura.agents.obstacles import Obstacles
from armatura.agents.passing import passing_velocities
from armatura.agents.pathfind import plan_paths
from armatura.agents.personal_space import Spaces
from armatura.agents.scenarios import Scenario
from armatura.agents.social import group_velocities
from armatura.errors import ValidationError
from armatura.limits import MAX_AGENT_STEPS, MAX_FRAMES, RAISE_FRAMES, check_max_frames

__all__ = ["DEFAULT_BEHAVIOURS", "CrowdRun", "Separation", "run", "separations"]

Progress = Callable[[int, int], None]
REPLAN_DISTANCE = 0.5  # m a behaviour's goal may move before the paths are planned again
DEFAULT_BEHAVIOURS = Path(__file__).resolve().parents[1] / "data" / "agents.toml"


@dataclass(frozen=True, slots=True)
class Separation:
    """Closest approach over a run: ``overlap`` is the deepest penetration as a fraction of the
    two radii's sum (0 when nobody touched), ``distance`` the smallest surface distance (m,
    negative when overlapping); for agent pairs and for agent-player pairs (NaN: no player)."""

    overlap: float
    distance: float
    player_overlap: float
    player_distance: float


@dataclass(frozen=True, slots=True)
class CrowdRun:
    """Recorded trajectories: ``times (T,)``, ``positions`` and ``velocities (T, N, 2)`` of the
    N agents (the player excluded), ``radii (N,)``, ``player (T, 2)`` (NaN when there is none),
    ``arrived (N,)`` the first time each agent was at its goal (NaN: never), ``states (T, N)``
    behaviour state indices (-1 without behaviours) and their ``state_names``."""

    scenario: Scenario
    times: Float
    positions: Float
    velocities: Float
    radii: Float
    goals: Float
    player: Float
    player_radius: float
    arrived: Float
    states: NDArray[np.int32]
    state_names: tuple[str, ...]

    @property
    def count(self) -> int:
        return int(self.positions.shape[1])

    @property
    def all_arrived(self) -> bool:
        return bool(np.all(np.isfinite(self.arrived)))


def _machine(scenario: Scenario) -> BehaviourMachine | None:
    if scenario.behaviours is None:
        return None
    path = DEFAULT_BEHAVIOURS if scenario.behaviours == "default" else Path(scenario.behaviours)
    return load_behaviours(path)


def run(
    scenario: Scenario,
    *,
    rng: np.random.Generator | None = None,
    progress: Progress | None = None,
    max_frames: int = MAX_FRAMES,
    max_agent_steps: int = MAX_AGENT_STEPS,
) -> CrowdRun:
    """Step ``scenario`` for its duration and record it (see the module docstring); a run with
    fixed goals and no player or behaviours ends early once every agent has arrived.

    ValidationError, before anything is allocated, when ``duration / dt`` is more than
    ``max_frames`` steps or agents times steps more than ``max_agent_steps``
    (:mod:`armatura.limits`)."""
    max_frames = check_max_frames(max_frames)
    if not isinstance(scenario, Scenario):
        raise ValidationError(f"scenario: expected a Scenario, got {type(scenario).__name__}")
    wanted = scenario.duration / scenario.dt
    if wanted > max_frames:
        raise ValidationError(
            f"duration: {scenario.duration:g} s in steps of dt = {scenario.dt:g} s is "
            f"{wanted:,.0f} steps, over the limit of {max_frames:,} {RAISE_FRAMES}"
        )
    if wanted * scenario.state.count > max_agent_steps:
        raise ValidationError(
            f"duration: {scenario.state.count:,} agents over {wanted:,.0f} steps are "
            f"{wanted * scenario.state.count:,.0f} agent-steps, over the limit of "
            f"{max_agent_steps:,} (armatura.limits.MAX_AGENT_STEPS; pass max_agent_steps= to "
            "raise it)"
        )
    rng = np.random.default_rng(0) if rng is None else rng
    state = scenario.state
    # with fixed goals and nothing else moving, the run ends when everyone has arrived
    stop_early = scenario.player is None and scenario.behaviours is None
    n = state.count
    has_player = scenario.player is not None
    if has_player:
        assert scenario.player is not None
        position, velocity = scenario.player.at(0.0)
        state = _with_player(state, position, velocity, scenario.player.radius)
    polygons = list(scenario.obstacles)
    walkable = None
    if scenario.walkable is not None:
        walkable = Walkable(scenario.walkable[0], scenario.walkable[1])
        polygons += list(walkable.obstacle_polygons())
    obstacles = Obstacles.from_polygons(polygons) if polygons else None
    machine = _machine(scenario)
    behaviour = BehaviourState.initial(machine, n) if machine is not None else None
    goals = state.goals[:n].copy()
    waypoints = _waypoints(walkable, state.positions[:n], goals) if walkable is not None else None
    planned = goals.copy()  # the goals the current waypoints lead to
    base_speeds = state.preferred_speeds.copy()
    steps = int(np.ceil(scenario.duration / scenario.dt - 1e-9))
    times: Float = np.arange(steps + 1, dtype=np.float64) * scenario.dt
    positions = np.empty((steps + 1, n, 2))
    velocities = np.empty((steps + 1, n, 2))
    player = np.full((steps + 1, 2), np.nan)
    states = np.full((steps + 1, n), -1, dtype=np.int32)
    arrived = np.full(n, np.nan)
    params = scenario.params
    manners = scenario.manners
    spaces = _spaces(manners, scenario, state.count) if manners is not None else None
    clearances = _clearances(manners, scenario, state.radii[:n])

    def record(k: int, s: CrowdState) -> None:
        positions[k] = s.positions[:n]
        velocities[k] = s.velocities[:n]
        if has_player:
            player[k] = s.positions[n]
        if behaviour is not None:
            states[k] = behaviour.state
        at_goal = (
            np.linalg.norm(s.positions[:n] - goals, axis=-1)
            <= max(params.arrival_distance, 0.05) + 0.05
        )
        arrived[np.isnan(arrived) & at_goal] = times[k]

    record(0, state)
    for k in range(1, steps + 1):
        t = times[k - 1]
        if has_player:
            assert scenario.player is not None
            position, velocity = scenario.player.at(float(t))
            state = _move_player(state, position, velocity)
        speeds = base_speeds
        if machine is not None and behaviour is not None:
            behaviour, goals, scale = behaviour_step(
                machine, behaviour, _agents_only(state, n), scenario.dt,
                player=state.positions[n] if has_player else None, rng=rng, **clearances,
            )  # fmt: skip
            speeds = base_speeds.copy()
            speeds[:n] = base_speeds[:n] * scale
            moved = np.linalg.norm(goals - planned, axis=-1) > REPLAN_DISTANCE
            if walkable is not None and np.any(moved):  # plan again only for new goals
                waypoints = _waypoints(walkable, state.positions[:n], goals)
                planned = goals.copy()
        current = goals
        if waypoints is not None:
            waypoints, current = follow(waypoints, state.positions[:n])
            assert walkable is not None
            waypoints, current = _shortcut(waypoints, walkable, state.positions[:n],
                                           state.radii[:n])  # fmt: skip
        state = dataclasses.replace(
            state, goals=_stack(current, state.goals[n:]), preferred_speeds=speeds
        )
        preferred = preferred_velocities(state, params=params)
        right_of_way = None
        if manners is not None:
            preferred, right_of_way = _mannered(
                preferred, state, n, manners, scenario, goals, walkable
            )
        state = step(state, scenario.dt, params, preferred=preferred, obstacles=obstacles,
                     spaces=spaces, right_of_way=right_of_way)  # fmt: skip
        record(k, state)
        if progress is not None:
            progress(k, steps)
        if stop_early and np.all(np.isfinite(arrived)):
            last = k
            break
    else:
        last = steps
    keep = slice(0, last + 1)
    times, positions, velocities = times[keep], positions[keep], velocities[keep]
    player, states = player[keep], states[keep]
    return CrowdRun(
        scenario, times, positions, velocities, state.radii[:n].copy(), goals.copy(),
        player, scenario.player.radius if scenario.player is not None else float("nan"),
        arrived, states, tuple(s.name for s in machine.states) if machine is not None else (),
    )  # fmt: skip


def _spaces(manners: Manners, scenario: Scenario, count: int) -> Spaces:
    """The personal spaces ORCA keeps: ``agent_gap`` around every agent, the player's kept
    egg (the last row) when there is a player."""
    spaces = Spaces.uniform(count, manners.agent_gap)
    ps = manners.player
    if scenario.player is not None and ps is not None:
        spaces = spaces.with_row(count - 1, side=ps.keep_side, back=ps.keep_side,
                                 front=ps.keep_front, anticipation=ps.keep_anticipation,
                                 horizon=ps.horizon)  # fmt: skip
    return spaces


def _clearances(manners: Manners | None, scenario: Scenario, radii: Float) -> dict[str, Any]:
    """The behaviours' share of the comfort terms: goals outside the player's preferred space
    (beside: ``PlayerSpace.side``), followers and queue slots ``agent_gap`` apart."""
    if manners is None:
        return {}
    out: dict[str, Any] = {"spacing": 2.0 * float(radii.max(initial=0.0)) + manners.agent_gap}
    if manners.player is not None and scenario.player is not None:
        out["player_clearance"] = radii + scenario.player.radius + manners.player.side
    return out


def _mannered(
    preferred: Float,
    state: CrowdState,
    n: int,
    manners: Manners,
    scenario: Scenario,
    goals: Float,
    walkable: Walkable | None,
) -> tuple[Float, NDArray[np.bool_] | None]:
    """Preferred velocities with the comfort terms, and who has the right of way this step
    (None: nobody).

    The group terms (Moussaïd et al. 2010) act on agents sharing a group id, fading out over
    the last ``GroupTerms.fade`` meters to each member's (final) goal, then passing the
    player (:mod:`armatura.agents.passing`). A member whose straight line to its group's
    centre passes within its radius of a wall of the walkable area walks alone until it sees
    the group again (cohesion through a wall pins it to the wall), and while it trails the
    group (``GroupTerms.rejoin``, :func:`_rejoining`) the others make way for it. Agents at
    their goals then make way for walkers (:mod:`armatura.agents.make_way`)."""
    out = np.array(preferred, dtype=np.float64, copy=True)
    to_goal = np.linalg.norm(goals - state.positions[:n], axis=1)
    g = manners.groups
    right_of_way = None
    if g is not None and scenario.groups is not None and np.any(scenario.groups >= 0):
        groups = scenario.groups
        if walkable is not None:
            member, label = _members(groups)
            groups = _in_sight(groups, member, label, state.positions[:n], state.radii[:n],
                               walkable)  # fmt: skip
            if g.rejoin:
                right_of_way = _rejoining(groups, member, label, to_goal, state.count)
        crowd = _crowded(state.positions[:n], groups, g.crowded)
        slowdown = np.where(crowd, g.crowded_slowdown, g.max_slowdown)
        grouped = group_velocities(
            state.positions[:n], state.velocities[:n], groups, out[:n],
            gaze=g.gaze, cohesion=g.cohesion, repulsion=g.repulsion, vision=g.vision,
            margin=g.margin, radii=state.radii[:n], tau=g.tau, max_speed=state.max_speeds[:n],
            max_slowdown=slowdown, pull_back=g.pull_back, slow_preferred=g.slow_preferred,
        )  # fmt: skip
        weight = np.clip(to_goal / g.fade, 0.0, 1.0) if g.fade > 0 else np.ones(n)
        out[:n] += weight[:, None] * (grouped - out[:n])
    if manners.make_way > 0:
        resting = to_goal <= 2.0 * state.radii[:n]
        out[:n] = make_way_velocities(
            state.positions[:n], out[:n], resting, reach=manners.make_way_reach,
            speed=manners.make_way,
        )  # fmt: skip
    if manners.player is not None and scenario.player is not None:
        out[:n] = passing_velocities(
            state.positions[:n], state.velocities[:n], out[:n], state.preferred_speeds[:n],
            state.radii[:n], state.positions[n], state.velocities[n], scenario.player.radius,
            manners.player,
        )  # fmt: skip
    return out, right_of_way


def _members(groups: NDArray[np.int64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The agents in a group (``groups >= 0``) and each one's group as ``0 .. G - 1``."""
    member = np.flatnonzero(groups >= 0)
    _, label = np.unique(groups[member], return_inverse=True)
    return member, label


def _rejoining(
    seen: NDArray[np.int64],
    member: NDArray[np.intp],
    label: NDArray[np.intp],
    to_goal: Float,
    count: int,
) -> NDArray[np.bool_] | None:
    """``(count,)``: the members (``member``, their groups ``label``, :func:`_members`) that a
    wall cuts off from their group (``seen`` -1, :func:`_in_sight`) while another member is
    nearer its goal: the one left behind at a door, its partner through. None when there are
    none. The others make way for them (``right_of_way`` of
    :func:`armatura.agents.crowd.step`), as people let a member of a group through to its
    companions; without it the crowd flowing past presses such a member along the wall
    beside the door frame, and others take the door between the two."""
    cut = seen[member] < 0
    if not np.any(cut):
        return None
    nearest = np.full(int(label.max()) + 1, np.inf)
    np.minimum.at(nearest, label, to_goal[member])
    out = np.zeros(count, dtype=bool)
    out[member] = cut & (to_goal[member] > nearest[label])
    return out if np.any(out) else None


def _shortcut(
    waypoints: Waypoints, walkable: Walkable, positions: Float, radii: Float
) -> tuple[Waypoints, Float]:
    """Skip the current waypoint of agents that already see the next one with twice their
    body's clearance (the crowd pushed them past it: turning back for it would fight the
    flow; twice, so that a line grazing a door frame is not taken for one)."""
    nxt = np.minimum(waypoints.index + 1, waypoints.counts - 1)
    ask = np.flatnonzero(nxt > waypoints.index)
    if ask.size:
        target = waypoints.points[ask, nxt[ask]]
        seen = walkable.segment_clearance(positions[ask], target) >= 2.0 * radii[ask]
        if np.any(seen):
            index = waypoints.index.copy()
            index[ask[seen]] += 1
            waypoints = Waypoints(waypoints.points, waypoints.counts, index)
    return waypoints, waypoints.current


def _crowded(positions: Float, groups: NDArray[np.int64], crowded: float) -> NDArray[np.bool_]:
    """Group members with more than ``crowded`` other agents within 1.2 m (centre to centre)."""
    member = np.flatnonzero(groups >= 0)
    out = np.zeros(len(positions), dtype=bool)
    if member.size:
        counts = cKDTree(positions).query_ball_point(positions[member], 1.2, return_length=True)
        out[member] = np.asarray(counts) - 1 > crowded
    return out


def _in_sight(
    groups: NDArray[np.int64],
    member: NDArray[np.intp],
    label: NDArray[np.intp],
    positions: Float,
    radii: Float,
    walkable: Walkable,
) -> NDArray[np.int64]:
    """``groups`` with -1 for members (``member``, their groups ``label``: :func:`_members`)
    whose body could not walk straight to their group's centroid: its segment there passes
    within the member's radius of a wall (a line through a door that grazes its frame does
    not count: the member walks its path through the door)."""
    count = np.bincount(label).astype(np.float64)
    centre = (
        np.stack([np.bincount(label, positions[member, c]) for c in (0, 1)], axis=-1)
        / count[:, None]
    )
    clear = walkable.segment_clearance(positions[member], centre[label]) >= radii[member]
    out = groups.copy()
    out[member[~clear]] = -1
    return out


def _stack(a: Float, b: Float) -> Float:
    return np.concatenate([a, b]) if b.size else np.asarray(a, dtype=np.float64).copy()


def _agents_only(state: CrowdState, n: int) -> CrowdState:
    if state.count == n:
        return state
    return CrowdState(
        state.positions[:n], state.velocities[:n], state.radii[:n], state.preferred_speeds[:n],
        state.max_speeds[:n], state.goals[:n], state.yields[:n], state.time,
    )  # fmt: skip


def _with_player(state: CrowdState, position: Float, velocity: Float, radius: float) -> CrowdState:
    speed = max(float(np.linalg.norm(velocity)), 1.0)
    return CrowdState(
        np.concatenate([state.positions, position[None]]),
        np.concatenate([state.velocities, velocity[None]]),
        np.append(state.radii, radius),
        np.append(state.preferred_speeds, speed),
        np.append(state.max_speeds, 3.0 * speed),
        np.concatenate([state.goals, position[None]]),
        np.append(state.yields, False),
        state.time,
    )


def _move_player(state: CrowdState, position: Float, velocity: Float) -> CrowdState:
    positions = state.positions.copy()
    velocities = state.velocities.copy()
    goals = state.goals.copy()
    positions[-1], velocities[-1] = position, velocity
    goals[-1] = position + velocity * 1.0  # the player goes where it is going; it never yields
    return dataclasses.replace(state, positions=positions, velocities=velocities, goals=goals)


def _waypoints(walkable: Walkable, starts: Float, goals: Float) -> Waypoints:
    paths = plan_paths(walkable, starts, goals)
    return Waypoints(paths.points, paths.counts, np.minimum(1, paths.counts - 1))


def separations(result: CrowdRun) -> Separation:
    """The closest approaches of a run (see :class:`Separation`); a loop over recorded frames,
    each a k-d tree query over the agents."""
    radii = result.radii
    reach = 2.0 * float(radii.max(initial=0.0))
    overlap, distance = 0.0, np.inf
    p_overlap, p_distance = np.nan, np.nan
    has_player = bool(np.any(np.isfinite(result.player)))
    if has_player:
        p_overlap, p_distance = 0.0, np.inf
    for k in range(result.times.size):
        p = result.positions[k]
        if result.count > 1:
            pairs = cKDTree(p).query_pairs(reach + 1.0, output_type="ndarray")
            if pairs.size:
                gap = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=-1)
                sum_r = radii[pairs[:, 0]] + radii[pairs[:, 1]]
                distance = min(distance, float(np.min(gap - sum_r)))
                overlap = max(overlap, float(np.max((sum_r - gap) / sum_r)))
        if has_player and np.all(np.isfinite(result.player[k])):
            gap = np.linalg.norm(p - result.player[k], axis=-1)
            sum_r = radii + result.player_radius
            p_distance = min(p_distance, float(np.min(gap - sum_r)))
            p_overlap = max(p_overlap, float(np.max((sum_r - gap) / sum_r)))
    return Separation(max(overlap, 0.0), distance, p_overlap, p_distance)
