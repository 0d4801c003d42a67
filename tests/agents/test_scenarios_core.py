"""Crowd scenarios of issue 9 with the ORCA step: no NaN, goals reached in a stated time, and the
deepest overlap between two agents (or an agent and the player, or an agent and a wall) under
1 % of the radius sum. Each test prints the minimum separation it measured (``pytest -s``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.spatial import cKDTree

from armatura.agents.crowd import CrowdParams, CrowdState, step
from armatura.agents.obstacles import Obstacles

DT = 0.1


def _separation(s: CrowdState) -> float:
    """The smallest centre distance over radius sum between any two agents."""
    if s.count < 2:
        return np.inf
    k = min(8, s.count)
    d, i = cKDTree(s.positions).query(s.positions, k=k)
    return float(np.min(d[:, 1:] / (s.radii[:, None] + s.radii[i[:, 1:]])))


def _wall_separation(s: CrowdState, obs: Obstacles, who: np.ndarray) -> float:
    _, dist, _ = obs.nearest(s.positions[who])
    return float(np.min(dist / s.radii[who]))


def _run(
    s: CrowdState,
    steps: int,
    *,
    obstacles: Obstacles | None = None,
    params: CrowdParams | None = None,
    until_arrived: bool = True,
):
    worst, wall = np.inf, np.inf
    for _ in range(steps):
        s = step(s, DT, params, obstacles=obstacles)
        assert np.all(np.isfinite(s.positions)) and np.all(np.isfinite(s.velocities))
        worst = min(worst, _separation(s))
        if obstacles is not None:
            wall = min(wall, _wall_separation(s, obstacles, np.arange(s.count)))
        if until_arrived and _arrived(s).all():
            break
    return s, worst, wall


def _arrived(s: CrowdState) -> np.ndarray:
    return np.linalg.norm(s.goals - s.positions, axis=1) <= 0.1


def _circle(n: int, spacing: float = 0.8) -> tuple[CrowdState, float]:
    radius = n * spacing / (2 * np.pi)
    a = 2 * np.pi * np.arange(n) / n
    p = radius * np.stack([np.cos(a), np.sin(a)], axis=1)
    return CrowdState.create(p, -p), radius


def test_circle_100_swap() -> None:
    """100 agents (0.8 m apart on a 12.7 m circle) reach the antipodes within 80 s."""
    s, _ = _circle(100)
    s, worst, _ = _run(s, 800)
    print(f"circle-100: arrived at t={s.time:.1f} s, minimum separation {worst:.4f}")
    assert _arrived(s).all() and s.time <= 80.0
    assert worst >= 0.99


def test_circle_1000_first_steps() -> None:
    """1,000 agents (127 m circle): the first 60 steps only (the full swap takes ~390 s of
    simulated time, minutes of wall time), checking separation and progress."""
    s, radius = _circle(1000)
    s, worst, _ = _run(s, 60, until_arrived=False)
    print(f"circle-1000 (60 steps): minimum separation {worst:.4f}")
    assert worst >= 0.99
    progress = radius - np.linalg.norm(s.positions, axis=1)
    assert np.all(progress > 0.5 * 1.3 * 6.0)


def test_crossing_flows() -> None:
    """Two perpendicular streams of 40 agents cross at the origin within 40 s."""
    rows = np.arange(8) * 0.8 - 2.8
    cols = np.arange(5) * 0.8
    east = np.array([(-10.0 - c, r) for c in cols for r in rows])
    north = np.array([(r, -10.0 - c) for c in cols for r in rows])
    start = np.vstack([east, north])
    goal = np.vstack([east + np.array([20.0, 0.0]), north + np.array([0.0, 20.0])])
    s, worst, _ = _run(CrowdState.create(start, goal), 400)
    print(f"crossing: arrived at t={s.time:.1f} s, minimum separation {worst:.4f}")
    assert _arrived(s).all() and s.time <= 40.0
    assert worst >= 0.99


def _door(width: float = 1.2) -> Obstacles:
    h = width / 2
    wall_a = np.array([[-0.2, h], [0.2, h], [0.2, 8.0], [-0.2, 8.0]])
    wall_b = np.array([[-0.2, -8.0], [0.2, -8.0], [0.2, -h], [-0.2, -h]])
    return Obstacles.from_polygons([wall_a, wall_b])


def test_bottleneck() -> None:
    """30 agents pass a 1.2 m door in a wall within 60 s, never entering the wall. ORCA is local:
    agents steer for the door until through it, then for their goals (the waypoints a navigation
    layer would give), passed as preferred velocities."""
    obs = _door()
    grid = np.array([(-3.0 - 0.8 * i, 0.8 * j - 2.0) for i in range(5) for j in range(6)])
    s = CrowdState.create(grid, grid * [-1.0, 1.0])
    door = np.array([0.6, 0.0])
    worst, wall = np.inf, np.inf
    for _ in range(600):
        target = np.where((s.positions[:, :1] < 0.3), door, s.goals)
        off = target - s.positions
        dist = np.linalg.norm(off, axis=1)
        speed = np.minimum(1.3, dist / 0.5) * (dist > 0.05)
        pref = off * (speed / np.maximum(dist, 1e-9))[:, None]
        s = step(s, DT, preferred=pref, obstacles=obs)
        assert np.all(np.isfinite(s.positions))
        worst = min(worst, _separation(s))
        wall = min(wall, _wall_separation(s, obs, np.arange(s.count)))
        if _arrived(s).all():
            break
    print(f"bottleneck: arrived at t={s.time:.1f} s, agent {worst:.4f}, wall {wall:.4f}")
    assert _arrived(s).all() and s.time <= 60.0
    assert worst >= 0.99 and wall >= 0.99


def _room_with_player(player_speed: float) -> CrowdState:
    grid = np.array([(1.2 * i - 4.2, 1.2 * j - 3.6) for i in range(8) for j in range(6)])
    start = np.vstack([[[-7.0, 0.0]], grid])
    goal = np.vstack([[[7.0, 0.0]], grid])
    return CrowdState.create(
        start,
        goal,
        preferred_speed=np.r_[player_speed, np.full(48, 1.3)],
        max_speed=np.r_[player_speed, np.full(48, 1.95)],
        yields=np.r_[False, np.ones(48, bool)],
    )


def test_player_walks_through_crowd() -> None:
    """A non-yielding player crosses a room of standing agents: it never deviates, and nobody
    overlaps it (or anyone) by more than 1 %."""
    s = _room_with_player(1.0)
    worst_player = np.inf
    worst = np.inf
    for _ in range(160):
        s = step(s, DT)
        assert s.positions[0, 1] == 0.0
        d = np.linalg.norm(s.positions[1:] - s.positions[0], axis=1) / (s.radii[1:] + s.radii[0])
        worst_player = min(worst_player, float(d.min()))
        worst = min(worst, _separation(s))
    print(f"player-room: player separation {worst_player:.4f}, all {worst:.4f}")
    assert s.positions[0, 0] == pytest.approx(7.0, abs=0.06)
    assert worst_player >= 0.99 and worst >= 0.99


def test_player_tracked_position_fed_each_frame() -> None:
    """The caller overwrites the player's position and velocity every frame (the VR case)."""
    s = _room_with_player(0.0)
    worst = np.inf
    for k in range(120):
        p = np.array([-7.0 + 0.1 * k, 0.3 * np.sin(0.1 * k)])
        v = np.array([1.0, 0.3 * np.cos(0.1 * k)])
        s = dataclasses.replace(
            s,
            positions=np.vstack([p, s.positions[1:]]),
            velocities=np.vstack([v, s.velocities[1:]]),
        )
        s = step(s, DT)
        d = np.linalg.norm(s.positions[1:] - p - v * DT, axis=1) / (s.radii[1:] + s.radii[0])
        worst = min(worst, float(d.min()))
    print(f"tracked player: separation {worst:.4f}")
    assert worst >= 0.99


def test_agents_coincident() -> None:
    """Two (and five) agents at the same point separate without NaN."""
    s = CrowdState.create(np.zeros((5, 2)), np.zeros((5, 2)))
    s = step(s, DT)
    assert np.all(np.isfinite(s.positions))
    assert _separation(s) >= 0.99
    s = CrowdState.create(np.zeros((2, 2)), [[1.0, 0.0], [1.0, 0.0]])
    s, worst, _ = _run(s, 5, until_arrived=False)
    assert worst >= 0.99


def test_agent_inside_obstacle_is_pushed_out() -> None:
    """An agent that starts inside a solid obstacle heads for the nearest free point, leaves,
    and then walks to its goal (documented behaviour: pushed out, no NaN)."""
    obs = Obstacles.from_polygons([[[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]])
    s = CrowdState.create([[0.6, 0.0]], [[5.0, 3.0]])
    s = step(s, DT, obstacles=obs)
    assert s.velocities[0, 0] > 0  # toward the nearest face, x = 1
    s, _, _ = _run(s, 100, obstacles=obs)
    assert not obs.contains(s.positions).any()
    assert _arrived(s).all()


def test_unreachable_goal_inside_obstacle() -> None:
    """A goal inside a solid obstacle: the agent stops at the nearest free point (a result after
    a bounded number of steps, not a hang)."""
    obs = Obstacles.from_polygons([[[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]])
    s = CrowdState.create([[-5.0, 0.3]], [[-0.6, 0.3]])  # nearest face: x = -1
    for _ in range(100):
        s = step(s, DT, obstacles=obs)
    np.testing.assert_allclose(s.positions[0], [-1.25, 0.3], atol=0.06)
    np.testing.assert_allclose(s.velocities[0], 0.0, atol=1e-9)


def test_zero_speed_agents_stand_and_are_avoided() -> None:
    """Agents with preferred speed 0 (so max speed 0) never move; walkers avoid them alone."""
    standing = np.array([[0.0, 0.0], [0.0, 1.6], [0.0, -1.6]])
    walkers = np.array([[-4.0, 0.05], [4.0, -0.05]])
    s = CrowdState.create(
        np.vstack([standing, walkers]),
        np.vstack([standing, walkers * [-1.0, 1.0]]),
        preferred_speed=[0.0, 0.0, 0.0, 1.3, 1.3],
    )
    s, worst, _ = _run(s, 150)
    np.testing.assert_array_equal(s.positions[:3], standing)
    assert worst >= 0.99
    assert _arrived(s).all()


def test_player_standing_in_doorway() -> None:
    """The player stands in the door: agents wait on their side and never pass through it."""
    obs = _door(width=1.0)
    agents = np.array([(-2.0 - 0.8 * i, 0.8 * j - 0.8) for i in range(3) for j in range(3)])
    start = np.vstack([[[0.0, 0.0]], agents])
    goal = np.vstack([[[0.0, 0.0]], agents * [-1.0, 1.0]])
    s = CrowdState.create(
        start,
        goal,
        yields=np.r_[False, np.ones(9, bool)],
        preferred_speed=np.r_[0.0, np.full(9, 1.3)],
        max_speed=np.r_[0.0, np.full(9, 1.95)],
    )
    worst = np.inf
    for _ in range(200):
        s = step(s, DT, obstacles=obs)
        d = np.linalg.norm(s.positions[1:] - s.positions[0], axis=1) / (s.radii[1:] + s.radii[0])
        worst = min(worst, float(d.min()))
        assert np.all(np.isfinite(s.positions))
    print(f"player in doorway: separation {worst:.4f}")
    np.testing.assert_array_equal(s.positions[0], [0.0, 0.0])
    assert worst >= 0.99
    assert np.all(s.positions[1:, 0] < 0.0)  # nobody got through
    assert _wall_separation(s, obs, np.arange(1, 10)) >= 0.99
