"""Look-at angles against scipy rotations, limits, clamping behind, and the eye-contact
schedule's statistics against the renewal-process closed forms."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation as R

from armatura.agents.attention import (
    LookLimits,
    eye_contact,
    eye_contact_schedule,
    gaze_targets,
    headings_from_velocities,
    look,
)
from armatura.errors import ValidationError

DEG = math.pi / 180


def gaze_direction(heading: np.ndarray, lk, t: int, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    """World gaze direction: body yaw, head yaw then pitch (up = -rotation about +X), eyes alike."""
    rot = (
        R.from_euler("y", heading)
        * R.from_euler("y", lk.head_yaw[t, n])
        * R.from_euler("x", -lk.head_pitch[t, n])
        * R.from_euler("y", lk.eye_yaw[t, n])
        * R.from_euler("x", -lk.eye_pitch[t, n])
    )
    return rot.apply([0.0, 0.0, 1.0])


def test_look_at_matches_scipy_rotations() -> None:
    rng = np.random.default_rng(0)
    n = 400
    pos = rng.uniform(-5, 5, (1, n, 2))
    heading = rng.uniform(-np.pi, np.pi, (1, n))
    targets = np.concatenate([pos[..., :1], np.full((1, n, 1), 1.6), pos[..., 1:]], -1)
    targets = targets + rng.normal(0, 2, (1, n, 3))
    d = targets[0] - np.stack([pos[0, :, 0], np.full(n, 1.6), pos[0, :, 1]], -1)
    local = R.from_euler("y", heading[0][:, None]).inv().apply(d)  # the target in the body frame
    yaw = np.arctan2(local[:, 0], local[:, 2])
    pitch = np.arctan2(local[:, 1], np.hypot(local[:, 0], local[:, 2]))
    inside = (np.abs(yaw) < 90 * DEG) & (np.abs(pitch) < 50 * DEG)
    lk = look([0.0], pos, heading, targets)
    assert inside.sum() > 100 and np.all(lk.on_target[0, inside])
    for i in np.flatnonzero(inside):
        g = gaze_direction(heading[0, i], lk, 0, i)
        assert np.allclose(g, d[i] / np.linalg.norm(d[i]), atol=1e-9)
    # the split: the head takes everything beyond the eye-only range (15 deg), up to its limit
    expected = np.clip(np.sign(yaw) * np.maximum(np.abs(yaw) - 15 * DEG, 0), -70 * DEG, 70 * DEG)
    assert np.allclose(lk.head_yaw[0], expected, atol=1e-12)


def test_small_shifts_are_eyes_only() -> None:
    yaw, pitch = 10 * DEG, -8 * DEG
    target = [[[math.sin(yaw) * math.cos(pitch) * 3, 1.6 + 3 * math.sin(pitch),
                math.cos(yaw) * math.cos(pitch) * 3]]]  # fmt: skip
    lk = look([0.0], [[[0.0, 0.0]]], [[0.0]], target)
    assert lk.head_yaw[0, 0] == 0 and lk.head_pitch[0, 0] == 0
    assert np.isclose(lk.eye_yaw[0, 0], yaw) and np.isclose(lk.eye_pitch[0, 0], pitch)
    assert lk.on_target[0, 0]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-10, 10), min_size=9, max_size=9),
    st.floats(0.3, 1.4),
    st.floats(0.1, 0.8),
    st.floats(0.2, 0.8),
)
def test_limits_never_exceeded(coords: list[float], head: float, pitch: float, eye: float) -> None:
    lim = LookLimits(head_yaw=head, head_pitch=pitch, eye_yaw=eye, eye_pitch=eye, eye_only=0.1)
    rng = np.random.default_rng(int(abs(coords[0]) * 1000))
    targets = rng.uniform(-10, 10, (20, 5, 3)) * np.abs(coords[1]) + np.array(coords[2:5])
    pos = rng.uniform(-3, 3, (20, 5, 2))
    lk = look(np.arange(20.0), pos, rng.uniform(-4, 4, (20, 5)), targets, limits=lim)
    assert np.all(np.abs(lk.head_yaw) <= head + 1e-12)
    assert np.all(np.abs(lk.head_pitch) <= pitch + 1e-12)
    assert np.all(np.abs(lk.eye_yaw) <= eye + 1e-12) and np.all(np.abs(lk.eye_pitch) <= eye + 1e-12)


def test_target_directly_behind_clamps_same_side() -> None:
    lk = look([0.0], [[[0.0, 0.0]]], [[0.0]], [[[0.0, 1.6, -3.0]]])
    assert np.isclose(abs(lk.head_yaw[0, 0]), 70 * DEG) and np.isclose(
        abs(lk.eye_yaw[0, 0]), 35 * DEG
    )
    assert np.sign(lk.head_yaw[0, 0]) == np.sign(lk.eye_yaw[0, 0])
    assert abs(lk.head_pitch[0, 0]) < 1e-9 and not lk.on_target[0, 0]


def test_target_circling_behind_does_not_flip() -> None:
    # the target is first seen on the agent's +X side, then jitters around straight behind
    angles = np.array([90, 120, 170, -178, 179, -175, 178, -170, -120, -100]) * DEG
    targets = np.stack([5 * np.sin(angles), np.full(10, 1.6), 5 * np.cos(angles)], -1)[:, None]
    lk = look(np.arange(10.0), np.zeros((10, 1, 2)), np.zeros((10, 1)), targets)
    behind = slice(1, 8)  # yaw beyond 105 deg: out of head + eye reach
    assert np.allclose(lk.head_yaw[behind, 0], 70 * DEG) and np.allclose(
        lk.eye_yaw[behind, 0], 35 * DEG
    )
    assert not lk.on_target[behind].any()
    assert lk.on_target[0, 0] and lk.on_target[9, 0] and lk.head_yaw[9, 0] < 0  # seen again: -X


def test_target_at_the_eyes_or_missing() -> None:
    lk = look([0.0], [[[1.0, 2.0], [0.0, 0.0]]], [[0.3, 0.0]], [[[1.0, 1.6, 2.0], [np.nan] * 3]])
    assert not lk.on_target.any()
    for a in (lk.head_yaw, lk.head_pitch, lk.eye_yaw, lk.eye_pitch):
        assert np.all(a == 0)


def test_head_speed_limits_the_head_and_eyes_make_up() -> None:
    lim = LookLimits(head_speed=math.radians(200))
    t = np.arange(0, 1, 0.02)
    yaw = np.where(t < 0.2, 0.0, 60 * DEG)  # a 60 deg gaze shift at 0.2 s
    targets = np.stack([3 * np.sin(yaw), np.full(t.size, 1.6), 3 * np.cos(yaw)], -1)[:, None]
    lk = look(t, np.zeros((t.size, 1, 2)), np.zeros((t.size, 1)), targets, limits=lim)
    assert np.all(np.abs(np.diff(lk.head_yaw[:, 0])) <= math.radians(200) * 0.02 + 1e-12)
    assert np.isclose(lk.head_yaw[-1, 0], 45 * DEG)  # settled at the instant split
    ok = lk.on_target[:, 0]
    total = lk.head_yaw[:, 0] + lk.eye_yaw[:, 0]
    assert np.allclose(total[ok], yaw[ok]) and ok[t > 0.4].all()


def test_look_rejects_bad_input() -> None:
    with pytest.raises(ValidationError, match="times"):
        look([1.0, 0.0], np.zeros((2, 1, 2)), np.zeros((2, 1)), np.zeros((2, 1, 3)))
    with pytest.raises(ValidationError, match="positions"):
        look([0.0], np.zeros((1, 1, 4)), np.zeros((1, 1)), np.zeros((1, 1, 3)))
    with pytest.raises(ValidationError, match="targets"):
        look([0.0], np.zeros((1, 1, 2)), np.zeros((1, 1)), np.zeros((1, 1, 2)))
    with pytest.raises(ValidationError, match="eye_only"):
        LookLimits(eye_only=1.0)
    with pytest.raises(ValidationError, match="head_yaw"):
        LookLimits(head_yaw=-0.1)


# ---- eye-contact schedule ----------------------------------------------------------------------


def runs(mask: np.ndarray, value: bool, dt: float) -> np.ndarray:
    """Durations of the complete runs of ``value`` in each column (edge runs dropped)."""
    out = []
    for col in mask.T:
        edges = np.flatnonzero(np.diff(col.astype(int))) + 1
        bounds = np.concatenate([[0], edges, [col.size]])
        for a, b in itertools.pairwise(bounds[1:-1]):
            if col[a] == value:
                out.append((b - a) * dt)
    return np.array(out)


@pytest.mark.parametrize("share", [0.2, 0.5])
def test_eye_contact_share_over_a_long_run(share: float) -> None:
    times = np.arange(0, 600, 0.05)
    s = eye_contact_schedule(times, 50, share=share, rng=np.random.default_rng(7))
    assert s.shape == (times.size, 50)
    assert abs(s.mean() - share) < 0.05
    assert np.all(np.abs(s.mean(axis=0) - share) < 0.15)  # every agent, not just the average


def test_bout_and_glance_durations_follow_gamma_means() -> None:
    dt, bout, away, shape = 0.01, 1.2, 2.0, 4.0
    s = eye_contact_schedule(np.arange(0, 600, dt), 30, share=None, bout=bout, glance_away=away,
                             shape=shape, rng=np.random.default_rng(3))  # fmt: skip
    on, off = runs(s, True, dt), runs(s, False, dt)
    assert on.size > 3000
    assert abs(on.mean() - bout) < 0.05 * bout and abs(off.mean() - away) < 0.05 * away
    assert abs(on.std() - bout / math.sqrt(shape)) < 0.1 * bout / math.sqrt(shape)
    assert abs(s.mean() - bout / (bout + away)) < 0.03


def test_schedule_agents_are_independent() -> None:
    s = eye_contact_schedule(np.arange(0, 300, 0.1), 40, share=0.4, rng=np.random.default_rng(1))
    c = np.corrcoef(s.T.astype(float))
    assert np.abs(c[np.triu_indices(40, 1)]).mean() < 0.08


def test_schedule_degenerate_shares_and_bad_input() -> None:
    times = np.arange(0, 10, 0.1)
    rng = np.random.default_rng(0)
    assert not eye_contact_schedule(times, 3, share=0.0, rng=rng).any()
    assert eye_contact_schedule(times, 3, share=1.0, rng=rng).all()
    assert eye_contact_schedule(times, 0, rng=rng).shape == (100, 0)
    with pytest.raises(ValidationError, match="exactly one"):
        eye_contact_schedule(times, 3, share=0.3, glance_away=2.0, rng=rng)
    with pytest.raises(ValidationError, match="share"):
        eye_contact_schedule(times, 3, share=1.5, rng=rng)
    with pytest.raises(ValidationError, match="bout"):
        eye_contact_schedule(times, 3, bout=0.0, rng=rng)


# ---- gating and targets ------------------------------------------------------------------------


def scene(player_xz: tuple[float, float], velocity: tuple[float, float] = (0.0, 0.0)):  # type: ignore[no-untyped-def]
    t = np.arange(3) * 0.1
    pos = np.zeros((3, 1, 2))
    vel = np.broadcast_to(np.array(velocity), (3, 1, 2))
    player = np.broadcast_to(np.array(player_xz), (3, 2))
    return t, pos, vel, player, np.ones((3, 1), dtype=bool)


def test_gaze_at_player_in_front_within_social_distance() -> None:
    t, pos, vel, player, sched = scene((0.5, 2.0))
    g = gaze_targets(t, pos, vel, player, sched)
    assert np.allclose(g[:, 0], [0.5, 1.6, 2.0])
    lk = look(t, pos, headings_from_velocities(vel), g)
    assert lk.on_target.all()


@pytest.mark.parametrize("where", [(0.0, -2.0), (0.0, 6.0)], ids=["behind", "too-far"])
def test_gaze_ahead_when_player_behind_or_far(where: tuple[float, float]) -> None:
    t, pos, vel, player, sched = scene(where)
    assert not eye_contact(t, pos, vel, player, sched).any()
    g = gaze_targets(t, pos, vel, player, sched, lookahead=3.0)
    assert np.allclose(g[:, 0], [0.0, 1.6, 3.0])  # ahead along +Z (never moved: heading 0)


def test_civil_inattention_when_passing() -> None:
    t, pos, vel, player, sched = scene((0.8, 1.5), velocity=(0.0, 1.3))
    assert not eye_contact(t, pos, vel, player, sched).any()  # walking past at 1.7 m: eyes down
    t, pos, vel, player, sched = scene((0.8, 3.5), velocity=(0.0, 1.3))
    assert eye_contact(t, pos, vel, player, sched).all()  # still 3.6 m away: a glance is fine


def test_speaker_when_not_looking_at_player() -> None:
    t = np.zeros(1)
    pos = np.array([[[0.0, 0.0], [1.0, 1.0]]])
    vel = np.zeros((1, 2, 2))
    g = gaze_targets(t, pos, vel, np.array([[0.0, 20.0]]), np.zeros((1, 2), bool),
                     speakers=np.array([[1, -1]]))  # fmt: skip
    assert np.allclose(g[0, 0], [1.0, 1.6, 1.0]) and np.allclose(g[0, 1], [1.0, 1.6, 4.0])


def test_headings_keep_last_direction_when_stopping() -> None:
    v = np.array([[[0.0, 0.0]], [[1.0, 0.0]], [[0.01, 0.0]], [[0.0, -1.0]]])
    h = headings_from_velocities(v)
    assert np.allclose(h[:, 0], [0.0, np.pi / 2, np.pi / 2, np.pi])


def test_headings_override_for_standing_agents() -> None:
    # standing at the origin, turned to face -Z: the player at -Z is in front, +Z is behind
    t, pos, vel, _, sched = scene((0.0, 0.0))
    facing = np.full((3, 1), np.pi)
    front = np.broadcast_to(np.array([0.0, -2.0]), (3, 2))
    assert eye_contact(t, pos, vel, front, sched, headings=facing).all()
    assert not eye_contact(t, pos, vel, -front, sched, headings=facing).any()
    g = gaze_targets(t, pos, vel, -front, sched, headings=facing, lookahead=2.0)
    assert np.allclose(g[:, 0], [0.0, 1.6, -2.0], atol=1e-12)  # ahead is now -Z
    with pytest.raises(ValidationError, match="headings"):
        eye_contact(t, pos, vel, front, sched, headings=np.zeros((3, 2)))
