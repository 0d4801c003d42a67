"""CrowdState, CrowdParams, preferred velocities and the step: validation and closed forms."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armatura.agents.crowd import CrowdParams, CrowdState, preferred_velocities, step
from armatura.agents.obstacles import Obstacles
from armatura.errors import ValidationError


def _two(**kw) -> CrowdState:
    return CrowdState.create([[0.0, 0.0], [1.0, 0.0]], [[5.0, 0.0], [1.0, 3.0]], **kw)


def test_create_defaults() -> None:
    s = _two(preferred_speed=[1.0, 2.0])
    assert s.count == 2
    np.testing.assert_array_equal(s.velocities, 0.0)
    np.testing.assert_allclose(s.max_speeds, [1.5, 3.0])
    np.testing.assert_array_equal(s.radii, 0.25)
    assert s.yields.dtype == np.bool_ and s.yields.all()
    assert s.time == 0.0


def test_state_arrays_are_read_only_copies() -> None:
    p = np.zeros((1, 2))
    s = CrowdState.create(p, p)
    p[0, 0] = 9.0
    assert s.positions[0, 0] == 0.0
    with pytest.raises(ValueError):
        s.positions[0, 0] = 1.0


def test_preferred_velocities_toward_goal_and_easing() -> None:
    s = CrowdState.create(
        [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]],
        [[3.0, 4.0], [0.2, 0.0], [0.01, 0.0]],
        preferred_speed=1.3,
    )
    v = preferred_velocities(s, params=CrowdParams(slowing_distance=0.5, arrival_distance=0.05))
    np.testing.assert_allclose(v[0], 1.3 * np.array([0.6, 0.8]))
    np.testing.assert_allclose(v[1], [1.3 * 0.2 / 0.5, 0.0])  # linear easing inside 0.5 m
    np.testing.assert_array_equal(v[2], 0.0)  # arrived


def test_step_single_agent_walks_straight() -> None:
    s = CrowdState.create([[0.0, 0.0]], [[10.0, 0.0]], preferred_speed=1.0)
    for _ in range(10):
        s = step(s, 0.1)
    np.testing.assert_allclose(s.positions, [[1.0, 0.0]], atol=1e-12)
    assert s.time == pytest.approx(1.0)


def test_step_does_not_mutate_its_input() -> None:
    s = _two()
    before = s.positions.copy()
    step(s, 0.1)
    np.testing.assert_array_equal(s.positions, before)


def test_two_agents_head_on_symmetric_detour() -> None:
    """Exactly opposed agents pass with point-symmetric paths, each stepping aside by half the
    radius sum (ORCA's minimal change: they just graze), and both arrive."""
    r = 0.25
    s = CrowdState.create([[-3.0, 0.0], [3.0, 0.0]], [[3.0, 0.0], [-3.0, 0.0]], radius=r)
    params = CrowdParams(separation_iterations=0)
    gap, lateral = np.inf, 0.0
    for _ in range(80):
        s = step(s, 0.1, params)
        np.testing.assert_allclose(s.positions[0], -s.positions[1], atol=1e-9)
        d = np.linalg.norm(s.positions[0] - s.positions[1])
        gap = min(gap, d)
        lateral = max(lateral, abs(s.positions[0, 1]))
    assert 2 * r * 0.999 <= gap <= 2 * r * 1.05
    assert lateral == pytest.approx(r, rel=0.1)  # half of the radius sum each
    np.testing.assert_allclose(s.positions, s.goals, atol=CrowdParams().arrival_distance)


def test_non_yielding_agent_keeps_its_course() -> None:
    s = CrowdState.create(
        [[-3.0, 0.0], [3.0, 0.0]], [[3.0, 0.0], [-3.0, 0.0]], yields=[False, True]
    )
    for _ in range(60):
        s = step(s, 0.1)
        assert s.positions[0, 1] == 0.0
        assert np.linalg.norm(s.positions[0] - s.positions[1]) >= 0.5 * 0.99


def test_right_of_way_the_other_takes_the_whole_detour() -> None:
    """Head on, the agent with the right of way keeps its line and the other steps aside by
    the whole radius sum (against half each in the symmetric case above); unlike a
    non-yielding agent it still stops at a wall across its path."""
    r = 0.25
    s = CrowdState.create([[-3.0, 0.0], [3.0, 0.0]], [[3.0, 0.0], [-3.0, 0.0]], radius=r)
    params = CrowdParams(separation_iterations=0)
    gap, lateral = np.inf, 0.0
    for _ in range(80):
        s = step(s, 0.1, params, right_of_way=[True, False])
        assert abs(s.positions[0, 1]) < 1e-9
        gap = min(gap, float(np.linalg.norm(s.positions[0] - s.positions[1])))
        lateral = max(lateral, abs(s.positions[1, 1]))
    assert 2 * r * 0.999 <= gap <= 2 * r * 1.05
    assert lateral == pytest.approx(2 * r, rel=0.1)  # the whole radius sum
    np.testing.assert_allclose(s.positions, s.goals, atol=CrowdParams().arrival_distance)

    wall = Obstacles.from_polygons([np.array([[1.0, -2.0], [1.4, -2.0], [1.4, 2.0], [1.0, 2.0]])])
    for ahead, yields in (([True], [True]), ([False], [False])):
        a = CrowdState.create([[-1.0, 0.0]], [[3.0, 0.0]], radius=r, yields=yields)
        for _ in range(40):
            a = step(a, 0.1, right_of_way=ahead, obstacles=wall)
        if yields[0]:  # right of way: kept out of the wall
            assert a.positions[0, 0] <= 1.0 - r + 1e-6
        else:  # not yielding: through it
            assert a.positions[0, 0] > 1.4


def test_right_of_way_among_themselves_and_with_the_player() -> None:
    """Two agents with the right of way share a detour half and half, as two without it; an
    agent with it still steps aside wholly for a non-yielding one (the player)."""
    r = 0.25
    params = CrowdParams(separation_iterations=0)
    start, goal = [[-3.0, 0.0], [3.0, 0.0]], [[3.0, 0.0], [-3.0, 0.0]]
    s = CrowdState.create(start, goal, radius=r)
    for _ in range(80):
        s = step(s, 0.1, params, right_of_way=[True, True])
        np.testing.assert_allclose(s.positions[0], -s.positions[1], atol=1e-9)
    np.testing.assert_allclose(s.positions, s.goals, atol=CrowdParams().arrival_distance)
    s = CrowdState.create(start, goal, radius=r, yields=[False, True])
    lateral = 0.0
    for _ in range(80):
        s = step(s, 0.1, params, right_of_way=[False, True])
        assert s.positions[0, 1] == 0.0
        assert np.linalg.norm(s.positions[0] - s.positions[1]) >= 2 * r * 0.99
        lateral = max(lateral, abs(s.positions[1, 1]))
    assert lateral == pytest.approx(2 * r, rel=0.1)


def test_step_rejects_bad_right_of_way() -> None:
    with pytest.raises(ValidationError, match=r"right_of_way: expected shape \(2,\)"):
        step(_two(), 0.1, right_of_way=[True])


def test_crowd_state_rejects_bad_positions() -> None:
    with pytest.raises(ValidationError, match="positions: expected shape"):
        CrowdState.create(np.zeros((3, 3)), np.zeros((3, 2)))


def test_crowd_state_rejects_nan() -> None:
    with pytest.raises(ValidationError, match="positions: expected finite"):
        CrowdState.create([[np.nan, 0.0]], [[0.0, 0.0]])


def test_crowd_state_rejects_goal_shape() -> None:
    with pytest.raises(ValidationError, match="goals: expected shape"):
        CrowdState.create(np.zeros((3, 2)), np.zeros((2, 2)))


def test_crowd_state_rejects_non_positive_radius() -> None:
    with pytest.raises(ValidationError, match="radii: expected values > 0"):
        _two(radius=0.0)


def test_crowd_state_rejects_negative_speed() -> None:
    with pytest.raises(ValidationError, match="preferred_speeds: expected values >= 0"):
        _two(preferred_speed=-1.0)
    with pytest.raises(ValidationError, match="max_speeds"):
        _two(max_speed=[-1.0, 1.0])


def test_crowd_state_rejects_wrong_count() -> None:
    with pytest.raises(ValidationError, match="radius: expected a scalar or shape"):
        _two(radius=[0.2, 0.3, 0.4])


def test_crowd_state_rejects_non_bool_yields() -> None:
    s = _two()
    with pytest.raises(ValidationError, match="yields"):
        dataclasses.replace(s, yields=np.array([1, 0]))


def test_crowd_state_rejects_bad_time() -> None:
    s = _two()
    with pytest.raises(ValidationError, match="time"):
        dataclasses.replace(s, time=float("nan"))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("neighbor_distance", 0.0),
        ("time_horizon", -1.0),
        ("obstacle_time_horizon", np.inf),
        ("arrival_distance", "x"),
        ("slowing_distance", 0),
        ("max_neighbors", -1),
        ("max_neighbors", 2.5),
        ("separation_iterations", True),
    ],
)
def test_crowd_params_rejects_bad_values(field: str, value: object) -> None:
    with pytest.raises(ValidationError, match=field):
        CrowdParams(**{field: value})


@pytest.mark.parametrize("dt", [0.0, -0.1, float("nan"), "0.1"])
def test_step_rejects_bad_dt(dt: object) -> None:
    with pytest.raises(ValidationError, match="dt"):
        step(_two(), dt)  # type: ignore[arg-type]


def test_step_rejects_bad_preferred() -> None:
    with pytest.raises(ValidationError, match="preferred: expected shape"):
        step(_two(), 0.1, preferred=np.zeros((3, 2)))


def test_step_rejects_bad_obstacles() -> None:
    with pytest.raises(ValidationError, match="obstacles: expected Obstacles"):
        step(_two(), 0.1, obstacles=[np.zeros((3, 2))])  # type: ignore[arg-type]


def test_step_empty_crowd() -> None:
    s = CrowdState.create(np.zeros((0, 2)), np.zeros((0, 2)))
    assert step(s, 0.1).count == 0
