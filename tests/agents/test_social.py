"""Hall's zones, the intrusion metric, the group terms and the player's personal space.

References: Hall's distances by hand, closed-form passing times, numerical integration on a
fine time grid computed here, and plain Euler simulations of the velocity terms.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.agents.social import (
    ZONE_NAMES,
    Zones,
    group_velocities,
    intrusions,
    personal_space_velocity,
    zone_of,
)
from armatura.errors import ValidationError


def test_hall_zones_by_hand() -> None:
    gaps = [-0.1, 0.0, 0.44, 0.45, 1.19, 1.2, 3.59, 3.6, 10.0]
    np.testing.assert_array_equal(zone_of(gaps), [0, 0, 0, 1, 1, 2, 2, 3, 3])
    assert [ZONE_NAMES[z] for z in zone_of([0.3, 1.0, 2.0, 5.0])] == list(ZONE_NAMES)
    assert zone_of(np.full((2, 3), 1.0)).shape == (2, 3)
    custom = Zones(intimate=0.3, personal=1.0, social=2.0)
    np.testing.assert_array_equal(zone_of([0.35, 1.5], zones=custom), [1, 2])


@pytest.mark.parametrize(
    "edges", [(0.0, 1.2, 3.6), (0.45, 0.45, 3.6), (0.45, 1.2, 1.0), (0.45, math.nan, 3.6)]
)
def test_zones_validation(edges: tuple[float, float, float]) -> None:
    with pytest.raises(ValidationError, match="Zones"):
        Zones(*edges)


def test_zone_of_nan() -> None:
    with pytest.raises(ValidationError, match="distance"):
        zone_of([0.5, math.nan])


def passing(b: float, v: float, times: np.ndarray) -> np.ndarray:
    """Two agents walking toward each other along x at speed v, lateral offset b."""
    a = np.stack([-5 + v * times, np.zeros_like(times)], axis=1)
    c = np.stack([5 - v * times, np.full_like(times, b)], axis=1)
    return np.stack([a, c], axis=1)


def test_intrusion_seconds_of_two_passing_agents_closed_form() -> None:
    rng = np.random.default_rng(0)
    times = np.sort(np.concatenate([[0.0, 10.0], rng.uniform(0, 10, 150)]))  # uneven frames
    b, v, radii = 0.9, 1.1, np.array([0.2, 0.3])
    result = intrusions(passing(b, v, times), times, radii=radii, zone="personal")
    reach = 1.2 + 0.5  # personal edge + both radii, centre to centre
    want = math.sqrt(reach**2 - b**2) / v  # relative speed 2v over a chord 2 sqrt(reach^2 - b^2)
    np.testing.assert_allclose(result.seconds, [want, want], rtol=1e-9)
    np.testing.assert_array_equal(result.worst_pair, [0, 1])
    assert result.worst_gap == pytest.approx(b - 0.5)
    assert result.worst_time == pytest.approx(5 / v)
    np.testing.assert_array_equal(result.player_seconds, [0, 0])
    social = intrusions(passing(b, v, times), times, radii=radii, zone="social")
    assert social.seconds[0] == pytest.approx(math.sqrt(4.1**2 - b**2) / v)


def test_intrusions_never_close() -> None:
    times = np.linspace(0, 10, 50)
    result = intrusions(passing(3.0, 1.0, times), times, zone="intimate")
    np.testing.assert_array_equal(result.seconds, [0, 0])
    np.testing.assert_array_equal(result.worst_pair, [-1, -1])
    assert result.worst_gap == math.inf


def test_player_intrusion_closed_form() -> None:
    times = np.linspace(0, 8, 33)
    b, v = 0.7, 1.3
    agents = np.stack(
        [np.stack([-5 + v * times, np.full_like(times, b)], 1), np.full((33, 2), 20.0)], axis=1
    )
    player = np.zeros((33, 2))
    result = intrusions(agents, times, player=player, player_radius=0.2, radii=[0.25, 0.25])
    reach = 1.2 + 0.25 + 0.2
    np.testing.assert_allclose(result.player_seconds, [2 * math.sqrt(reach**2 - b**2) / v, 0])
    np.testing.assert_array_equal(result.seconds, [0, 0])


def test_intrusions_union_counts_overlap_once() -> None:
    times = np.array([0.0, 1.0, 3.0])
    still = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0]])  # 1 and 2 are both close to 0
    result = intrusions(np.repeat(still[None], 3, axis=0), times)
    np.testing.assert_allclose(result.seconds, [3.0, 3.0, 3.0])


def test_intrusions_coincident_agents() -> None:
    times = np.array([0.0, 0.5])
    result = intrusions(np.zeros((2, 2, 2)), times, radii=[0.2, 0.3])
    np.testing.assert_allclose(result.seconds, [0.5, 0.5])
    assert result.worst_gap == pytest.approx(-0.5)


def test_intrusions_single_frame() -> None:
    result = intrusions(np.zeros((1, 3, 2)), [0.0])
    np.testing.assert_array_equal(result.seconds, np.zeros(3))


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 2**31), st.sampled_from(["intimate", "personal", "social"]))
def test_intrusions_match_fine_sampling(seed: int, zone: str) -> None:
    rng = np.random.default_rng(seed)
    t_count, n = 12, 15
    times = np.cumsum(rng.uniform(0.05, 0.3, t_count))
    positions = np.cumsum(rng.normal(0, 0.4, (t_count, n, 2)), axis=0) + rng.uniform(-3, 3, (n, 2))
    radii = rng.uniform(0.1, 0.4, n)
    result = intrusions(positions, times, radii=radii, zone=zone)
    edge = {"intimate": 0.45, "personal": 1.2, "social": 3.6}[zone]
    sub = 400  # midpoint rule on a fine grid inside every frame interval
    s = (np.arange(sub) + 0.5) / sub
    fine = positions[:-1, None] + s[None, :, None, None] * (positions[1:] - positions[:-1])[:, None]
    gap = np.linalg.norm(fine[..., :, None, :] - fine[..., None, :, :], axis=-1)
    gap -= radii[:, None] + radii[None, :]
    np.fill_diagonal(gap.reshape(-1, n, n)[0], np.inf)
    gap[..., np.arange(n), np.arange(n)] = np.inf
    inside = np.any(gap < edge, axis=-1)  # (T-1, sub, N)
    want = np.sum(inside.mean(axis=1) * np.diff(times)[:, None], axis=0)
    np.testing.assert_allclose(result.seconds, want, atol=3 * np.diff(times).max() / sub + 1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"times": [0.0, 0.0, 1.0]}, "times"),
        ({"times": [0.0, 1.0]}, "times"),
        ({"zone": "public"}, "zone"),
        ({"radii": [0.2, -0.1]}, "radii"),
        ({"player": np.zeros((2, 2))}, "player"),
        ({"positions": np.zeros((3, 2))}, "positions"),
    ],
    ids=["repeated_time", "time_count", "public_zone", "negative_radius", "player_shape", "2d"],
)
def test_intrusions_validation(kwargs: dict, match: str) -> None:
    args = {"positions": np.zeros((3, 2, 2)), "times": [0.0, 1.0, 2.0], **kwargs}
    with pytest.raises(ValidationError, match=match):
        intrusions(args.pop("positions"), args.pop("times"), **args)


def walk_group(on: bool, steps: int = 300, dt: float = 0.1) -> tuple[float, np.ndarray]:
    """Three members walking +x at different preferred speeds; worst distance to centroid."""
    p = np.array([[0.0, -0.6], [0.0, 0.0], [0.0, 0.6]])
    v = np.zeros((3, 2))
    preferred = np.array([[1.1, 0.0], [1.3, 0.0], [1.5, 0.0]])
    worst = 0.0
    for _ in range(steps):
        v = group_velocities(p, v, np.zeros(3, int), preferred, max_speed=2.0) if on else preferred
        p = p + dt * v
        worst = max(worst, float(np.linalg.norm(p - p.mean(axis=0), axis=1).max()))
    return worst, p


def test_group_term_keeps_group_together_and_abreast() -> None:
    worst, p = walk_group(True)
    assert worst < 1.5
    assert np.ptp(p[:, 0]) < 0.6  # side by side: small spread along the walking direction
    assert p[:, 0].mean() > 0.8 * 1.1 * 30  # and still walking
    drift, q = walk_group(False)
    assert drift > 5.0 and np.ptp(q[:, 0]) == pytest.approx(0.4 * 30)


def test_group_gaze_and_cohesion_by_hand() -> None:
    p = np.array([[1.0, 0.0], [0.0, 0.0], [10.0, 10.0]])
    v = np.array([[1.3, 0.0], [1.3, 0.0], [1.0, 0.0]])
    preferred = np.array([[1.3, 0.0], [1.2, 0.0], [1.0, 0.0]])
    out = group_velocities(p, v, np.array([7, 7, -1]), preferred, gaze=1.0)
    # member 0 leads: the other member is straight behind (180 degrees), head turn 90 degrees
    np.testing.assert_allclose(out[0], preferred[0] - 0.5 * 1.0 * (math.pi / 2) * v[0])
    np.testing.assert_allclose(out[1], preferred[1])  # sees the leader, 0.5 m from the centre
    np.testing.assert_allclose(out[2], preferred[2])  # walks alone
    far = group_velocities(p * 3, v, np.array([7, 7, -1]), preferred, gaze=0.0)
    np.testing.assert_allclose(far[1], preferred[1] + 0.5 * 3.0 * np.array([1.0, 0.0]))


def test_group_repulsion_is_reciprocal() -> None:
    p = np.array([[0.0, 0.0], [0.0, 0.6]])
    v = np.zeros((2, 2))
    out = group_velocities(p, v, np.array([0, 0]), np.zeros((2, 2)), margin=0.3)
    np.testing.assert_allclose(out.sum(axis=0), 0.0, atol=1e-12)
    assert out[0, 1] < 0 < out[1, 1]


def test_group_single_member_and_zero_speed_unchanged() -> None:
    p = np.array([[0.0, 0.0], [5.0, 0.0]])
    preferred = np.array([[1.0, 0.0], [0.0, 0.0]])
    out = group_velocities(p, np.zeros((2, 2)), np.array([3, 4]), preferred)
    np.testing.assert_array_equal(out, preferred)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"groups": np.zeros(3, int)}, "groups"),
        ({"groups": np.zeros(2)}, "groups"),
        ({"groups": np.array([-2, 0])}, "groups"),
        ({"gaze": -1.0}, "gaze"),
        ({"vision": 4.0}, "vision"),
        ({"velocities": np.zeros((3, 2))}, "velocities"),
    ],
    ids=["group_count", "float_groups", "bad_id", "negative_gaze", "vision", "velocities"],
)
def test_group_validation(kwargs: dict, match: str) -> None:
    args = {
        "positions": np.zeros((2, 2)),
        "velocities": np.zeros((2, 2)),
        "groups": np.zeros(2, int),
        "preferred": np.zeros((2, 2)),
        **kwargs,
    }
    with pytest.raises(ValidationError, match=match):
        group_velocities(
            args.pop("positions"),
            args.pop("velocities"),
            args.pop("groups"),
            args.pop("preferred"),
            **args,
        )


def test_personal_space_unconcerned_agents_unchanged() -> None:
    p = np.array([[-10.0, 0.0], [3.0, 0.0], [0.0, 5.0]])
    preferred = np.array([[-1.3, 0.0], [1.3, 0.0], [1.0, 0.0]])  # far, walking away, passing wide
    out = personal_space_velocity(p, preferred, [0.0, 0.0])
    np.testing.assert_array_equal(out, preferred)


def test_personal_space_head_on_turns_left_keeping_speed() -> None:
    out = personal_space_velocity([[-4.0, 0.0]], [[1.3, 0.0]], [0.0, 0.0])
    assert np.linalg.norm(out[0]) == pytest.approx(1.3)
    assert out[0, 1] > 0.5  # left of +x in (x, z) is +z


def test_personal_space_walker_keeps_distance() -> None:
    def walk(on: bool) -> float:
        p, goal, player = np.array([[-6.0, 0.1]]), np.array([6.0, 0.1]), np.zeros(2)
        closest = np.inf
        for _ in range(120):
            to_goal = goal - p
            pref = 1.3 * to_goal / np.linalg.norm(to_goal, axis=1, keepdims=True)
            v = personal_space_velocity(p, pref, player) if on else pref
            p = p + 0.1 * v
            closest = min(closest, float(np.linalg.norm(p - player)) - 0.5)
        assert np.linalg.norm(p[0] - goal) < 0.2  # still gets there
        return closest

    with_term, without = walk(True), walk(False)
    assert without < 0.0  # straight through the player
    assert with_term > 0.45  # kept out of the intimate zone


def test_personal_space_standing_agent_retreats() -> None:
    out = personal_space_velocity([[0.9, 0.0]], [[0.0, 0.0]], [0.0, 0.0], retreat=0.5)
    assert out[0, 0] > 0 and out[0, 1] == 0
    assert out[0, 0] == pytest.approx(0.5 * (1 - (0.9 - 0.5) / 1.2))


def test_personal_space_agent_on_player() -> None:
    out = personal_space_velocity([[0.0, 0.0]], [[0.0, 0.0]], [0.0, 0.0])
    assert np.all(np.isfinite(out))
    out = personal_space_velocity([[0.0, 0.0]], [[1.0, 0.0]], [0.0, 0.0])
    assert np.all(np.isfinite(out)) and np.linalg.norm(out) > 0


def test_personal_space_validation() -> None:
    with pytest.raises(ValidationError, match="player"):
        personal_space_velocity(np.zeros((2, 2)), np.zeros((2, 2)), [0.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match="preferred"):
        personal_space_velocity(np.zeros((2, 2)), np.zeros((3, 2)), [0.0, 0.0])
    with pytest.raises(ValidationError, match="horizon"):
        personal_space_velocity(np.zeros((2, 2)), np.zeros((2, 2)), [0.0, 0.0], horizon=-1.0)


def test_player_standing_in_doorway() -> None:
    from armatura.agents.crowd import CrowdState, preferred_velocities, step
    from armatura.agents.navigation import Walkable, follow
    from armatura.agents.obstacles import Obstacles
    from armatura.agents.pathfind import plan_paths

    # two rooms joined by a 1.2 m door in a 0.4 m wall (two wall pieces leaving 0.1 m slits
    # at the outer walls, too narrow for anyone); the player stands in the door
    wall = np.array([[-0.2, 0.6], [0.2, 0.6], [0.2, 2.9], [-0.2, 2.9]])
    room = Walkable.rectangle([-5, -3], [5, 3], holes=[wall, wall * [1, -1]])
    obstacles = Obstacles.from_polygons(room.obstacle_polygons())
    way = plan_paths(room, [[-3.0, 0.5]], [[3.0, 0.0]]).waypoints()
    state = CrowdState.create(
        [[-3.0, 0.5], [0.0, 0.0]], [[3.0, 0.0], [0.0, 0.0]], yields=[True, False]
    )
    closest = np.inf
    for _ in range(100):
        way, goal = follow(way, state.positions[:1])
        state = replace(state, goals=np.concatenate([goal, [[0.0, 0.0]]]))
        preferred = preferred_velocities(state)
        preferred[:1] = personal_space_velocity(state.positions[:1], preferred[:1], [0.0, 0.0])
        state = step(state, 0.1, preferred=preferred, obstacles=obstacles)
        # the caller owns the player: it stays in the door
        positions = np.concatenate([state.positions[:1], [[0.0, 0.0]]])
        state = replace(state, positions=positions, velocities=state.velocities * [[1], [0]])
        closest = min(closest, float(np.linalg.norm(state.positions[0])) - 0.5)
    assert np.all(np.isfinite(state.positions))
    assert closest > 0.45  # kept out of the player's intimate zone (ORCA alone: no overlap)
    assert state.positions[0, 0] < 0.0  # the door is blocked: the agent waits on its side
    assert room.clearance(state.positions[:1])[0] > 0.25 - 0.01
