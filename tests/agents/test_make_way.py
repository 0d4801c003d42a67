"""Making way (``agents.make_way``): the sideways step of a resting agent checked against its
closed form, and the deadlock it exists for (a walker boxed in by four agents standing at their
goals, closer together than its body is wide) resolved in a run, against the same run without
it; a member whose line to its group runs along a door frame walks its own path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from armatura.agents.crowd import CrowdState
from armatura.agents.make_way import make_way_velocities
from armatura.agents.manners import Manners
from armatura.agents.run import run
from armatura.agents.scenarios import Scenario
from armatura.errors import ValidationError


def test_step_aside_matches_its_closed_form() -> None:
    # a walker at the origin heading +x at 1 m/s; resting agents beside its line ahead, dead
    # ahead, behind it, and out of reach
    p = np.array([[0.0, 0.0], [0.5, 0.2], [0.5, 0.0], [-0.5, 0.1], [1.5, 0.0]])
    pref = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])
    resting = np.array([False, True, True, True, True])
    out = make_way_velocities(p, pref, resting, reach=1.0, speed=0.5)
    np.testing.assert_allclose(out[0], pref[0])  # the walker itself is unchanged
    np.testing.assert_allclose(out[1], [0.0, 0.5 * (1.0 - math.hypot(0.5, 0.2))])  # away, up
    np.testing.assert_allclose(out[2], [0.0, 0.5 * 0.5])  # dead ahead: to the walker's left
    np.testing.assert_allclose(out[3:], 0.0)  # behind the walker, or beyond reach


def test_two_walkers_add_and_slow_walkers_do_not_count() -> None:
    p = np.array([[0.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    pref = np.array([[0.0, 0.0], [0.3, 0.6], [0.05, -0.05]])
    out = make_way_velocities(p, pref, [True, False, False], reach=1.5, speed=1.0)
    d = np.array([0.3, 0.6]) / math.hypot(0.3, 0.6)
    side = np.array([0.0, 1.0]) - np.dot([0.0, 1.0], d) * d
    weight = 1.0 - 1.0 / 1.5
    np.testing.assert_allclose(out[0], weight * side / np.linalg.norm(side))
    # the second walker's 0.07 m/s is under `walking` (0.1): it asks nobody to move


def test_bad_input_names_the_argument() -> None:
    with pytest.raises(ValidationError, match="reach"):
        make_way_velocities(np.zeros((2, 2)), np.zeros((2, 2)), [True, False], reach=0.0)
    with pytest.raises(ValidationError, match="resting"):
        make_way_velocities(np.zeros((2, 2)), np.zeros((2, 2)), [True])
    with pytest.raises(ValidationError, match="make_way_reach"):
        Manners(make_way_reach=0.0)


def _boxed(manners: Manners) -> Scenario:
    # four agents standing at goals 0.8 m apart (0.3 m between bodies 0.5 m wide); the fifth
    # stands in their middle and must leave between two of them for its goal below
    goals = np.array([[0.4, 0.4], [-0.4, 0.4], [0.4, -0.4], [-0.4, -0.4], [0.4, -1.6]])
    start = goals.copy()
    start[4] = [0.0, 0.0]
    state = CrowdState.create(start, goals, radius=0.25, preferred_speed=1.0)
    return Scenario("boxed", state, duration=20.0, dt=0.05, manners=manners)


def test_agents_at_their_goals_make_way_for_a_boxed_in_walker() -> None:
    stuck = run(_boxed(Manners(make_way=0.0)))
    freed = run(_boxed(Manners()))
    assert np.isnan(stuck.arrived[4])  # plain ORCA: it waits between them for ever
    assert freed.arrived[4] < 10.0
    assert np.all(np.isfinite(freed.arrived))  # and those that made way went back
    final = freed.positions[-1]
    assert np.abs(final - freed.goals).max() < 0.15


def test_a_member_whose_line_grazes_a_door_frame_walks_alone() -> None:
    from armatura.agents.navigation import Walkable
    from armatura.agents.run import _in_sight, _members

    room = np.array([[-8.0, -8.0], [10.0, -8.0], [10.0, 8.0], [-8.0, 8.0]])
    wall = (np.array([[-0.2, 0.6], [0.2, 0.6], [0.2, 7.9], [-0.2, 7.9]]),
            np.array([[-0.2, -7.9], [0.2, -7.9], [0.2, -0.6], [-0.2, -0.6]]))  # fmt: skip
    walkable = Walkable(room, wall)
    groups = np.array([0, 0, 1, 1])
    # pair 0: one member through the door, the other beside its frame, their centre's line
    # passing 0.06 m from the frame's corner; pair 1: both in front of the door, in full view
    p = np.array([[-0.6, 0.7], [2.0, -0.4], [-1.0, 0.3], [-1.0, -0.3]])
    centre = p[:2].mean(axis=0)
    assert 0.0 < float(walkable.segment_clearance(p[:1], centre[None])[0]) < 0.25
    out = _in_sight(groups, *_members(groups), p, np.full(4, 0.25), walkable)
    # the member by the frame walks its own path; the one through the door sees the centre
    np.testing.assert_array_equal(out, [-1, 0, 1, 1])
