"""Procedural stepping, checked against closed forms and the CMU walk's real ankles."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from armatura.anim.sample import sample
from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.skeleton.fk import local_to_model
from armatura.vr.locomotion import Footsteps, StepParams, plan_footsteps
from assets import TEST_DATA

DATA = TEST_DATA
WALK = DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh"
OFFSETS = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]])
ANKLE = 0.08
UP = np.array([0.0, 1.0, 0.0])


def straight(speed: float, seconds: float = 10.0, rate: float = 90.0, yaw: float = 0.0):
    t = np.arange(round(seconds * rate)) / rate
    direction = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
    pelvis = np.array([0.0, 0.9, 0.0]) + speed * t[:, None] * direction
    return t, pelvis, np.full(t.shape, yaw)


def lifts(fs: Footsteps, foot: int) -> np.ndarray:
    p = fs.planted[:, foot]
    return np.flatnonzero(p[:-1] & ~p[1:])  # last planted frame before each swing


def landings(fs: Footsteps, foot: int) -> np.ndarray:
    p = fs.planted[:, foot]
    return np.flatnonzero(~p[:-1] & p[1:]) + 1


def check_invariants(fs: Footsteps, *, floor: float = 0.0) -> None:
    params = StepParams()
    pos = fs.positions
    both = fs.planted[1:] & fs.planted[:-1]
    moved = np.abs(np.diff(pos, axis=0)).max(axis=-1)
    assert np.all(moved[both] == 0.0), "a planted foot moved"
    assert not np.any(~fs.planted[:, 0] & ~fs.planted[:, 1]), "both feet in the air"
    assert np.all(pos[fs.planted][:, 1] == floor + ANKLE)
    assert np.all(pos[..., 1] >= floor + ANKLE) and np.all(
        pos[..., 1] <= floor + ANKLE + params.step_height + 1e-12
    )
    np.testing.assert_allclose(np.linalg.norm(fs.forward, axis=-1), 1.0, atol=1e-12)
    assert np.all(fs.forward[..., 1] == 0.0)


def test_straight_walk_alternates_with_constant_steps() -> None:
    speed = 1.2
    t, pelvis, heading = straight(speed)
    fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE)
    check_invariants(fs)
    order = sorted([(k, 0) for k in lifts(fs, 0)] + [(k, 1) for k in lifts(fs, 1)])
    feet = [f for _, f in order]
    assert len(feet) >= 14
    assert all(a != b for a, b in itertools.pairwise(feet)), feet
    for foot in range(2):
        land = landings(fs, foot)[1:]  # after the first step
        length = np.diff(fs.positions[land, foot, 2])
        period = np.diff(t[land])
        np.testing.assert_allclose(length, length[0], atol=1e-9)
        np.testing.assert_allclose(length, speed * period, atol=1e-9)  # feet keep up
        np.testing.assert_allclose(fs.positions[land, foot, 0], OFFSETS[foot, 0], atol=1e-12)
    # human range: cadence 1.8-2 steps/s, step length 0.55-0.75 m at 1.2 m/s
    steps_per_s = 2.0 / np.diff(t[landings(fs, 0)[1:]]).mean()
    assert 1.7 < steps_per_s < 2.1


def test_step_period_closed_form() -> None:
    # swing 0.4 s and double support 0.1 s on a 100 Hz grid: a foot lands every 2 x 0.5 s
    params = StepParams(swing_duration=0.4, swing_speedup=0.0, double_support=0.1)
    t, pelvis, heading = straight(1.2, rate=100.0)
    fs = plan_footsteps(
        t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE, params=params
    )
    for foot in range(2):
        land = landings(fs, foot)[1:]
        np.testing.assert_allclose(np.diff(t[land]), 1.0, atol=1e-9)
        np.testing.assert_allclose(np.diff(fs.positions[land, foot, 2]), 1.2, atol=1e-9)
        swing = t[land] - t[lifts(fs, foot)[1 : len(land) + 1]]
        np.testing.assert_allclose(swing, 0.4, atol=1e-9)
        # the foot lands ahead of the pelvis by v * prediction * (swing + double support)
        ahead = fs.positions[land, foot, 2] - pelvis[land, 2]
        np.testing.assert_allclose(ahead, 1.2 * 0.5 * 0.5, atol=1e-9)
        # constant velocity: one minimum-jerk segment, s(u) = 10u^3 - 15u^4 + 6u^5
        for a in lifts(fs, foot)[1:4]:
            z0, z1 = fs.positions[a, foot, 2], fs.positions[a + 40, foot, 2]
            for frames in (10, 20, 39):
                u = frames / 40
                s = 10 * u**3 - 15 * u**4 + 6 * u**5
                np.testing.assert_allclose(
                    fs.positions[a + frames, foot, 2], z0 + s * (z1 - z0), atol=1e-9
                )


def test_swing_lift_peaks_at_step_height() -> None:
    rate, params = 90.0, StepParams()
    t, pelvis, heading = straight(1.2, rate=rate)
    fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE)
    for foot in range(2):
        for a, b in zip(lifts(fs, foot), landings(fs, foot), strict=False):
            lift = fs.positions[a : b + 1, foot, 1] - ANKLE
            u_gap = 0.5 / (rate * (t[b] - t[a]))  # frames fall at most half a frame off mid-swing
            assert lift.max() <= params.step_height + 1e-12
            assert lift.max() >= params.step_height * math.cos(math.pi * u_gap) ** 2 - 1e-12
            mid = a + int(np.argmax(lift))
            assert abs(t[mid] - 0.5 * (t[a] + t[b])) <= 0.5 / rate + 1e-9


def test_faster_walking_takes_quicker_steps() -> None:
    rate = 90.0
    swings = {}
    for speed in (0.6, 2.0):
        t, pelvis, heading = straight(speed, rate=rate)
        fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE)
        swings[speed] = t[landings(fs, 0)[1:4]] - t[lifts(fs, 0)[1:4]]
    # documented: 0.5 s - 0.08 s per m/s, frame-quantized upward
    for speed, dur in swings.items():
        want = 0.5 - 0.08 * speed
        assert np.all(dur >= want - 1e-9) and np.all(dur < want + 1 / rate + 1e-9)


@pytest.mark.parametrize("yaw", [math.pi / 2, -2.0])
def test_heading_convention_left_foot_on_the_left(yaw: float) -> None:
    t = np.arange(90) / 90.0
    pelvis = np.tile([0.5, 0.9, -0.2], (90, 1))
    offsets = np.array([[0.1, 0.3, 0.05], [-0.12, 0.3, 0.02]])  # y is ignored
    fs = plan_footsteps(t, pelvis, np.full(90, yaw), ankle_offsets=offsets, ankle_height=ANKLE)
    forward = np.array([math.sin(yaw), 0.0, math.cos(yaw)])  # +Z turned toward +X by yaw
    left = np.cross(UP, forward)  # +Y x forward points to the body's left
    rel = fs.positions[-1] - pelvis[-1]
    np.testing.assert_allclose(rel @ left, [0.1, -0.12], atol=1e-12)
    np.testing.assert_allclose(rel @ forward, [0.05, 0.02], atol=1e-12)
    np.testing.assert_allclose(fs.forward[-1], [forward, forward], atol=1e-12)


def test_standing_still_never_steps() -> None:
    t = np.arange(900) / 90.0
    pelvis = np.tile([0.3, 0.9, -1.0], (900, 1))
    fs = plan_footsteps(t, pelvis, np.full(900, 0.4), ankle_offsets=OFFSETS, ankle_height=ANKLE)
    assert fs.planted.all()
    check_invariants(fs)


def test_off_balance_body_settles_then_never_steps() -> None:
    t = np.arange(900) / 90.0
    pelvis = np.tile([0.0, 0.9, 0.0], (900, 1))
    start = np.array([[0.4, 0.0, 0.1], [-0.1, 0.0, 0.05]])  # left 0.32 m off, right 0.05 m
    fs = plan_footsteps(
        t, pelvis, np.zeros(900), ankle_offsets=OFFSETS, ankle_height=ANKLE,
        initial_positions=start,
    )  # fmt: skip
    check_invariants(fs)
    assert len(lifts(fs, 0)) == 1 and len(lifts(fs, 1)) == 0
    assert lifts(fs, 0)[0] == 0
    np.testing.assert_allclose(fs.positions[-1, 0], [0.1, ANKLE, 0.0], atol=1e-12)
    np.testing.assert_allclose(fs.positions[-1, 1], [-0.1, ANKLE, 0.05], atol=1e-12)


def test_small_offset_below_threshold_does_not_step() -> None:
    t = np.arange(300) / 90.0
    pelvis = np.tile([0.0, 0.9, 0.0], (300, 1))
    start = np.array([[0.2, 0.0, 0.05], [-0.1, 0.0, 0.0]])  # 0.112 m < 0.12 m
    fs = plan_footsteps(
        t, pelvis, np.zeros(300), ankle_offsets=OFFSETS, ankle_height=ANKLE,
        initial_positions=start,
    )  # fmt: skip
    assert fs.planted.all()


def test_turn_in_place_steps_past_the_angle_threshold() -> None:
    rate = 90.0
    t = np.arange(round(3 * rate)) / rate
    heading = np.radians(90.0) * t / 3.0
    pelvis = np.tile([0.0, 0.9, 0.0], (t.size, 1))
    fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE)
    check_invariants(fs)
    first = min(lifts(fs, 0).min(), lifts(fs, 1).min()) + 1  # first frame in the air
    # the rotation alone moves a desired foot 2 * 0.1 * sin(35/2 deg) = 0.06 m < 0.12 m
    crossing = np.flatnonzero(heading > math.radians(35.0))[0]
    assert first == crossing + 1  # lift-off at the crossing frame, in the air the next
    assert fs.planted[: crossing + 1].all()
    np.testing.assert_allclose(fs.forward[-1, :, 0], math.sin(heading[-1]), atol=0.3)


def test_crouch_keeps_feet_planted() -> None:
    t = np.arange(270) / 90.0
    pelvis = np.zeros((270, 3))
    pelvis[:, 1] = 0.9 - 0.4 * np.clip(t - 0.5, 0.0, 1.0)  # down 0.4 m in one second
    fs = plan_footsteps(t, pelvis, np.zeros(270), ankle_offsets=OFFSETS, ankle_height=ANKLE)
    assert fs.planted.all()
    np.testing.assert_array_equal(fs.positions, np.broadcast_to(fs.positions[0], (270, 2, 3)))


def test_single_frame() -> None:
    fs = plan_footsteps(
        [0.0], [[1.0, 0.9, 2.0]], [0.0], ankle_offsets=OFFSETS, ankle_height=ANKLE, floor=0.5
    )
    np.testing.assert_allclose(fs.positions[0], [[1.1, 0.58, 2.0], [0.9, 0.58, 2.0]])
    assert fs.planted.all()


def test_explicit_velocity_is_used() -> None:
    t, pelvis, heading = straight(0.0, seconds=3.0)
    velocity = np.zeros((t.size, 3))
    velocity[t >= 1.0, 2] = 1.0  # claims motion the path does not show
    fs = plan_footsteps(
        t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE, velocity=velocity
    )
    assert fs.planted[t < 1.0].all()
    # both feet settle at offset + v * 0.5 * (swing 0.5 - 0.08 + double support 0.12)
    np.testing.assert_allclose(fs.positions[-1, :, 2], 0.27, atol=1e-12)
    assert len(lifts(fs, 0)) == len(lifts(fs, 1)) == 1


@settings(max_examples=25, deadline=None)
@given(
    speed=st.floats(0.0, 2.0),
    turn=st.floats(-1.5, 1.5),
    sway=st.floats(0.0, 0.1),
    rate=st.sampled_from([30.0, 72.0, 90.0, 120.0]),
)
def test_trajectories_are_continuous(speed: float, turn: float, sway: float, rate: float) -> None:
    t = np.arange(round(6 * rate)) / rate
    heading = turn * np.sin(0.5 * t)
    pelvis = np.zeros((t.size, 3))
    pelvis[:, 0] = sway * np.sin(6.0 * t) + 0.3 * np.sin(0.4 * t)
    pelvis[:, 1] = 0.9 - 0.1 * np.sin(t)
    pelvis[:, 2] = speed * t
    fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE)
    check_invariants(fs)
    # a foot never jumps: per frame at most (its greatest swing distance) x the minimum-jerk
    # peak slope 1.875 / (min swing 0.3 s) + the target's drift, at these speeds < 12 m/s
    jump = np.linalg.norm(np.diff(fs.positions, axis=0), axis=-1)
    assert jump.max() <= 12.0 / rate


def cmu_walk():
    data = bvh.read(WALK, scale=CMU_TO_METERS)
    skeleton, clip = data.skeleton, data.clip
    t = np.arange(clip.start, clip.end, 1.0 / 60.0)
    pos = local_to_model(skeleton, sample(clip, skeleton, t))[..., :3, 3]
    j = {n: i for i, n in enumerate(skeleton.names)}
    hips = pos[:, j["Hips"]]
    across = pos[:, j["LeftHip"]] - pos[:, j["RightHip"]]  # the hips' left direction
    forward = np.cross(across, UP)  # left x up = forward (CMU's rest hips are not +Z facing)
    heading = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    ankles = pos[:, [j["LeftAnkle"], j["RightAnkle"]]]
    return t, hips, heading, ankles


def real_step_count(t: np.ndarray, ankles: np.ndarray) -> int:
    """Swings of the real ankles: horizontal speed > 0.4 m/s, gaps < 0.1 s merged, > 10 cm."""
    speed = np.linalg.norm(np.gradient(ankles[..., [0, 2]], t, axis=0), axis=-1)
    count = 0
    for foot in range(2):
        edges = np.diff(np.r_[0, (speed[:, foot] > 0.4).astype(int), 0])
        runs: list[list[int]] = []
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            if runs and t[a] - t[runs[-1][1] - 1] < 0.1:
                runs[-1][1] = b
            else:
                runs.append([a, b])
        moved = [np.linalg.norm(ankles[b - 1, foot] - ankles[a, foot]) for a, b in runs]
        count += sum(m > 0.1 for m in moved)
    return count


def test_cmu_walk_against_real_ankles() -> None:
    t, hips, heading, ankles = cmu_walk()
    # calibration from the standing first frame: stance in the heading frame, symmetrized
    c, s = math.cos(heading[0]), math.sin(heading[0])
    rel = ankles[0][:, [0, 2]] - hips[0, [0, 2]]
    side, ahead = c * rel[:, 0] - s * rel[:, 1], s * rel[:, 0] + c * rel[:, 1]
    width, z = float(np.abs(side).mean()), float(ahead.mean())
    offsets = np.array([[width, 0.0, z], [-width, 0.0, z]])
    ankle = float(np.percentile(ankles[..., 1], 5))
    fs = plan_footsteps(t, hips, heading, ankle_offsets=offsets, ankle_height=ankle)
    error = np.linalg.norm(fs.positions - ankles, axis=-1)
    planned = len(lifts(fs, 0)) + len(lifts(fs, 1))
    real = real_step_count(t, ankles)
    # a feet-under-the-pelvis baseline (feet slide, no stepping) on the same calibration
    baseline = np.stack(
        [hips[:, 0, None] + np.cos(heading)[:, None] * offsets[:, 0]
         + np.sin(heading)[:, None] * z,
         np.full((t.size, 2), ankle),
         hips[:, 2, None] - np.sin(heading)[:, None] * offsets[:, 0]
         + np.cos(heading)[:, None] * z],
        axis=-1,
    )  # fmt: skip
    base_error = np.linalg.norm(baseline - ankles, axis=-1).mean()
    print(
        f"cmu_131_01: mean ankle error {100 * error.mean():.1f} cm (sliding baseline "
        f"{100 * base_error:.1f} cm), steps planned {planned} vs real {real}"
    )
    assert abs(planned - real) <= 0.3 * real
    # measured 35.0 cm (30.2 cm while the first frame's velocity looked one frame ahead; the
    # plan is causal now): the subject lunges and stands 0.8 m wide
    assert error.mean() < 0.37
    assert error.mean() < 1.4 * base_error  # measured 1.34x
    check_invariants(fs, floor=ankle - ANKLE)


# --- validation -----------------------------------------------------------------------------


def plan(**kw):
    args = {
        "times": np.arange(5) / 90.0,
        "pelvis": np.zeros((5, 3)),
        "heading": np.zeros(5),
        "ankle_offsets": OFFSETS,
        "ankle_height": ANKLE,
    }
    args.update(kw)
    times, pelvis, heading = args.pop("times"), args.pop("pelvis"), args.pop("heading")
    return plan_footsteps(times, pelvis, heading, **args)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"pelvis": np.zeros((4, 3))}, r"pelvis: expected shape \(5, 3\), got \(4, 3\)"),
        ({"pelvis": np.zeros((5, 2))}, r"pelvis: expected shape \(5, 3\)"),
        ({"heading": np.zeros(6)}, r"heading: expected shape \(5,\), got \(6,\)"),
        ({"ankle_offsets": np.zeros((3, 3))}, r"ankle_offsets: expected shape \(2, 3\)"),
        ({"times": np.array([0.0, 0.1, 0.1, 0.2, 0.3])}, "times: expected strictly increasing"),
        ({"times": np.array([0.0, 0.2, 0.1, 0.3, 0.4])}, "times: expected strictly increasing"),
        ({"times": np.zeros((5, 1))}, r"times: expected shape \(T,\)"),
        ({"times": np.zeros(0), "pelvis": np.zeros((0, 3))}, "T >= 1"),
        ({"times": np.array([0.0, np.nan, 1, 2, 3])}, "times: expected finite"),
        ({"pelvis": np.full((5, 3), np.nan)}, "pelvis: expected finite"),
        ({"heading": np.array([0.0, 0, np.inf, 0, 0])}, "heading: expected finite"),
        ({"ankle_offsets": np.full((2, 3), np.nan)}, "ankle_offsets: expected finite"),
        ({"ankle_height": math.nan}, "ankle_height: expected a finite number"),
        ({"ankle_height": "0.1"}, "ankle_height: expected a finite number"),
        ({"floor": math.inf}, "floor: expected a finite number"),
        ({"velocity": np.zeros((5, 2))}, r"velocity: expected shape \(5, 3\)"),
        ({"initial_positions": np.zeros(3)}, r"initial_positions: expected shape \(2, 3\)"),
        ({"params": {"distance_threshold": 0.1}}, "params: expected StepParams"),
        ({"pelvis": [["a", "b", "c"]] * 5}, "pelvis: expected an array of numbers"),
    ],
)
def test_plan_footsteps_rejects(kw: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        plan(**kw)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"distance_threshold": 0.0}, "distance_threshold: expected > 0"),
        ({"angle_threshold": -1.0}, "angle_threshold: expected a finite number >= 0"),
        ({"step_height": math.nan}, "step_height: expected a finite number"),
        ({"swing_duration": 0.2}, "swing_duration: expected >= min_swing_duration"),
        ({"double_support": True}, "double_support: expected a number"),
        ({"prediction": "half"}, "prediction: expected a number"),
    ],
)
def test_step_params_reject(kw: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        StepParams(**kw)


def test_footsteps_rejects_mismatched_shapes() -> None:
    good = np.zeros((3, 2, 3))
    with pytest.raises(ValidationError, match=r"positions: expected shape \(3, 2, 3\)"):
        Footsteps(np.arange(3.0), np.zeros((4, 2, 3)), good, np.ones((3, 2), bool))
    with pytest.raises(ValidationError, match="planted: expected a bool array"):
        Footsteps(np.arange(3.0), good, good, np.ones((3, 2)))


def test_cues_time_the_steps() -> None:
    # walking at 1.2 m/s with a double-support cue every 0.5 s: every step starts on a cue
    # frame (not the 0.12 s double-support gap), the swing fits the cue period, feet alternate
    t, pelvis, heading = straight(1.2, seconds=6.0)
    cues = np.zeros(t.size, dtype=bool)
    cues[45::45] = True
    fs = plan_footsteps(t, pelvis, heading, ankle_offsets=OFFSETS, ankle_height=ANKLE, cues=cues)
    starts = np.sort(np.concatenate([lifts(fs, 0), lifts(fs, 1)]))
    later = starts[t[starts] > 1.5]  # once two cues have given the period
    assert later.size >= 8
    assert np.all(cues[later])
    feet = [0 if k in set(lifts(fs, 0)) else 1 for k in later]
    assert all(a != b for a, b in itertools.pairwise(feet))
    check_invariants(fs)


def test_cues_rejects_bad_shape() -> None:
    with pytest.raises(ValidationError, match=r"cues: expected a bool array of shape \(5,\)"):
        plan(cues=np.zeros(4, dtype=bool))
