"""Social forces wired into the shipped scenes: groups in crossing stay closer together than
in the same run without the comfort terms, the bottleneck keeps its deadline with them, and
every agent arrives by the stated deadline; the group terms' options (slow the preferred
velocity, never pull back, limit the slow-down) by hand."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from armatura.agents.comfort import Comfort, comfort
from armatura.agents.run import CrowdRun, _members, _rejoining, run
from armatura.agents.scenarios import scenario
from armatura.agents.social import group_velocities


def _both(name: str) -> tuple[Comfort, Comfort, CrowdRun, CrowdRun]:
    spec = scenario(name)
    assert spec.manners is not None and spec.groups is not None
    assert np.count_nonzero(spec.groups >= 0) >= 0.5 * spec.state.count
    with_terms = run(spec)
    plain = run(dataclasses.replace(spec, manners=None))
    on, off = comfort(with_terms), comfort(plain)
    for c in (on, off):
        assert c.arrivals.within, c.arrivals
        assert c.agents.gap > -0.01 * 0.5  # bodies apart (1 % of the radius sum)
    assert on.groups.groups == off.groups.groups > 20
    return on, off, with_terms, plain


def _between_at_the_door(result: CrowdRun, groups: np.ndarray) -> tuple[float, float]:
    """Over the pairs: the mean number of agents that pass the door (the wall at x = 0)
    between a pair's two members, and the mean seconds between the two."""
    x = result.positions[:, :, 0]
    through = np.argmax(x > 0.0, axis=0)
    assert np.all(x[through, np.arange(x.shape[1])] > 0.0)  # everyone went through
    rank = np.argsort(np.argsort(through, kind="stable"), kind="stable")
    between, seconds = [], []
    for g in np.unique(groups[groups >= 0]):
        a, b = np.flatnonzero(groups == g)
        between.append(abs(int(rank[a]) - int(rank[b])) - 1)
        seconds.append(abs(result.times[through[a]] - result.times[through[b]]))
    return float(np.mean(between)), float(np.mean(seconds))


def test_crossing_keeps_groups_together() -> None:
    on, off, _, _ = _both("crossing")  # walkers of different paces (1.1 to 1.5 m/s) drift apart
    assert on.groups.mean < 0.7 * off.groups.mean
    assert on.groups.p95 < 0.5 * off.groups.p95
    assert on.groups.share_together > off.groups.share_together + 0.05


def test_bottleneck_keeps_its_deadline_with_groups() -> None:
    """Pairs keep closer than without the terms, and go through the door one after the
    other: a member left behind at the door has the right of way (GroupTerms.rejoin), so few
    others pass between the two (plain ORCA: about 11 of the 60)."""
    on, off, with_terms, plain = _both("bottleneck")
    assert on.groups.share_together > off.groups.share_together + 0.05
    assert on.groups.mean < 0.85 * off.groups.mean and on.groups.p95 < off.groups.p95
    groups = with_terms.scenario.groups
    assert groups is not None
    between, seconds = _between_at_the_door(with_terms, groups)
    plain_between, plain_seconds = _between_at_the_door(plain, groups)
    assert between < 3.5 and between < 0.4 * plain_between
    assert seconds < 2.5 and seconds < 0.5 * plain_seconds


def test_rejoining_marks_the_member_left_behind() -> None:
    """Of each pair a wall cuts apart, the member farther from its goal; never a member in
    sight of its group, nor an agent outside groups, nor the player's row."""
    groups = np.array([0, 0, 1, 1, -1, 2, 2])
    seen = np.array([-1, -1, 1, 1, -1, -1, 2])  # pair 0 cut apart; pair 1 in sight; 6 sees 5
    to_goal = np.array([4.0, 1.0, 5.0, 2.0, 9.0, 6.0, 3.0])
    got = _rejoining(seen, *_members(groups), to_goal, count=8)
    assert got is not None
    np.testing.assert_array_equal(got, [True, False, False, False, False, True, False, False])
    assert _rejoining(groups, *_members(groups), to_goal, count=8) is None


def test_gaze_slows_the_preferred_velocity_by_hand() -> None:
    p = np.array([[1.0, 0.0], [0.0, 0.0]])
    v = np.array([[0.3, 1.0], [1.3, 0.0]])  # member 0 is being pushed sideways
    preferred = np.array([[1.3, 0.0], [1.2, 0.0]])
    heading = v[0] / np.linalg.norm(v[0])
    # the head turn: the other member is straight behind, at 180 degrees of (-1, 0) from it
    angle = math.acos(np.clip(np.dot(heading, [-1.0, 0.0]), -1.0, 1.0))
    alpha = angle - math.pi / 2
    out = group_velocities(p, v, np.array([0, 0]), preferred, gaze=1.0, cohesion=0.0,
                           slow_preferred=True, max_slowdown=0.9)  # fmt: skip
    np.testing.assert_allclose(out[0], preferred[0] * (1.0 - min(0.5 * alpha, 0.9)))
    capped = group_velocities(p, v, np.array([0, 0]), preferred, gaze=10.0, cohesion=0.0,
                              slow_preferred=True, max_slowdown=0.3)  # fmt: skip
    np.testing.assert_allclose(capped[0], 0.7 * preferred[0])


def test_cohesion_never_pulls_back() -> None:
    # member 0 is 4 m ahead (+x) and 1 m aside of member 1: the pull toward the centre is
    # (-2, -0.5) / |.|; without pulling back only its sideways part is left
    p = np.array([[4.0, 1.0], [0.0, 0.0]])
    v = np.zeros((2, 2))
    preferred = np.array([[1.0, 0.0], [1.0, 0.0]])
    back = group_velocities(p, v, np.array([5, 5]), preferred, gaze=0.0, repulsion=0.0)
    fwd = group_velocities(p, v, np.array([5, 5]), preferred, gaze=0.0, repulsion=0.0,
                           pull_back=False)  # fmt: skip
    u = np.array([-2.0, -0.5]) / math.hypot(2.0, 0.5)
    np.testing.assert_allclose(back[0], preferred[0] + 0.5 * 3.0 * u)
    np.testing.assert_allclose(fwd[0], preferred[0] + 0.5 * 3.0 * np.array([0.0, u[1]]))
    np.testing.assert_allclose(fwd[1], back[1])  # the one behind is pulled forward either way


def test_plaza_blocks_rotate_and_arrive() -> None:
    """The plaza-10000 layout at 400 agents (2 x 2 blocks of 100): every goal is another
    agent's grid point 11 m away, and all arrive by the deadline with bodies apart."""
    from armatura.agents.run import separations
    from armatura.agents.scenarios import _plaza

    spec = _plaza(400)
    goals, start = spec.state.goals, spec.state.positions
    assert len(np.unique(goals.round(6), axis=0)) == 400
    np.testing.assert_allclose(np.linalg.norm(goals - start, axis=1), 11.0, atol=0.25)
    result = run(spec)
    assert result.all_arrived and float(np.nanmax(result.arrived)) <= spec.deadline
    assert separations(result).overlap < 0.01
