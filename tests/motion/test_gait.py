"""The walk / run generator, checked from FK positions of the sampled clip."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from armatura.anim import Clip, sample
from armatura.app.gait import run_gait
from armatura.app.units import read_bvh_in_meters
from armatura.errors import ValidationError
from armatura.motion import GaitParams, generate_gait, humanoid_skeleton, styled_gait_params
from armatura.motion.gait import heel_point
from armatura.motion.skating import clip_foot_skating
from armatura.skeleton import Skeleton, local_to_model, model_positions

SPEEDS = [0.8, 1.4, 2.0, 3.5]
DURATION = 2.5
FPS = 60.0


def positions(clip: Clip, skeleton: Skeleton, fps: float = FPS) -> tuple[np.ndarray, np.ndarray]:
    """Times and model positions ``(T, J, 3)`` sampled at ``fps`` over the clip."""
    t = np.arange(clip.start, clip.end + 1e-9, 1.0 / fps)
    return t, local_to_model(skeleton, sample(clip, skeleton, t))[..., :3, 3]


def contacts(p: np.ndarray, tolerance: float = 5e-4) -> list[np.ndarray]:
    """Runs of frames where the joint track ``p (T, 3)`` is at its lowest height."""
    idx = np.flatnonzero(p[:, 1] <= p[:, 1].min() + tolerance)
    return [s for s in np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1) if s.size > 1]


def sliding(p: np.ndarray) -> float:
    """The largest distance a joint moves from where it landed, over its contact runs."""
    return max(float(np.max(np.linalg.norm(p[s] - p[s[0]], axis=1))) for s in contacts(p))


def heel_and_toe(
    clip: Clip, skeleton: Skeleton, t: np.ndarray
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Left and right heels and toes ``(T, 3)``; the heel is the gait's (docs/gait.md): on the
    toe's level, a quarter of the ankle-to-toe length behind the ankle, in the foot's frame."""
    model = local_to_model(skeleton, sample(clip, skeleton, t))
    heels, toes = [], []
    for side in ("Left", "Right"):
        foot, toe = skeleton.index(side + "Foot"), skeleton.index(side + "Toes")
        offset = skeleton.rest.translation[toe]  # the humanoid's rest rotations are identity
        heel = np.array([0.0, offset[1], -0.25 * np.hypot(offset[0], offset[2]), 1.0])
        heels.append((model[:, foot] @ heel)[:, :3])
        toes.append(model[:, toe, :3, 3])
    return heels, toes


def cycle_duration(t: np.ndarray, p: np.ndarray) -> float:
    """Mean time between successive landings of one foot (full runs only)."""
    onsets = [t[s[0]] for s in contacts(p) if s[0] > 0]
    return float(np.mean(np.diff(onsets)))


@pytest.fixture(scope="module")
def skeleton() -> Skeleton:
    return humanoid_skeleton()


@pytest.fixture(scope="module", params=SPEEDS)
def walk(
    request: pytest.FixtureRequest, skeleton: Skeleton
) -> tuple[float, np.ndarray, np.ndarray]:
    speed = float(request.param)
    clip = generate_gait(skeleton, GaitParams(speed=speed), duration=DURATION)
    t, p = positions(clip, skeleton)
    return speed, t, p


def test_humanoid_skeleton_shape() -> None:
    sk = humanoid_skeleton(1.8)
    p = positions_rest(sk)
    assert len(sk) == 21
    assert p[:, 1].min() == pytest.approx(0.0, abs=1e-12)
    assert p[sk.index("Head"), 1] > 1.5
    assert p[sk.index("LeftHand"), 0] > 0 > p[sk.index("RightHand"), 0]
    with pytest.raises(ValidationError):
        humanoid_skeleton(-1.0)


def positions_rest(sk: Skeleton) -> np.ndarray:
    return model_positions(sk)


@pytest.mark.parametrize("joint", ["LeftFoot", "RightFoot", "LeftToes", "RightToes"])
def test_planted_feet_do_not_slide(
    walk: tuple[float, np.ndarray, np.ndarray], skeleton: Skeleton, joint: str
) -> None:
    speed, _, p = walk
    foot = p[:, skeleton.index(joint)]
    assert len(contacts(foot)) >= 2
    assert sliding(foot) < 0.01, f"{joint} slides at {speed} m/s"


def test_root_travels_speed_times_duration(
    walk: tuple[float, np.ndarray, np.ndarray], skeleton: Skeleton
) -> None:
    speed, t, p = walk
    hips = p[:, skeleton.index("Hips")]
    assert hips[-1, 2] - hips[0, 2] == pytest.approx(speed * (t[-1] - t[0]), rel=0.01)


def test_feet_stay_above_the_ground(walk: tuple[float, np.ndarray, np.ndarray]) -> None:
    _, _, p = walk
    assert p[..., 1].min() > -1e-3


def test_knees_bend_forward(walk: tuple[float, np.ndarray, np.ndarray], skeleton: Skeleton) -> None:
    _, _, p = walk
    for side in ("Left", "Right"):
        hip, knee, ankle = (
            p[:, skeleton.index(side + n)] for n in ("UpperLeg", "LowerLeg", "Foot")
        )
        axis = (ankle - hip) / np.linalg.norm(ankle - hip, axis=1, keepdims=True)
        off = (knee - hip) - np.sum((knee - hip) * axis, axis=1, keepdims=True) * axis
        assert off[:, 2].min() > -1e-6
        assert off[:, 2].max() > 0.01


def test_duty_factor_walk_and_run(
    walk: tuple[float, np.ndarray, np.ndarray], skeleton: Skeleton
) -> None:
    # a foot is down while its toe or its heel is (the toe is up just after heel strike)
    speed, t, _ = walk
    clip = generate_gait(skeleton, GaitParams(speed=speed), duration=DURATION)
    heels, toes = heel_and_toe(clip, skeleton, t)
    down_l, down_r = (np.minimum(h[:, 1], p[:, 1]) < 5e-4 for h, p in zip(heels, toes, strict=True))
    if speed > 2.2:
        assert down_l.mean() < 0.5 and np.any(~down_l & ~down_r)  # flight phases
    else:
        assert down_l.mean() > 0.5 and not np.any(~down_l & ~down_r)  # always supported


def test_cadence_matches_params(skeleton: Skeleton) -> None:
    params = GaitParams(speed=1.4, cadence=1.8)
    t, p = positions(generate_gait(skeleton, params, duration=4.0), skeleton)
    assert cycle_duration(t, p[:, skeleton.index("LeftToes")]) == pytest.approx(2 / 1.8, rel=0.03)


def test_arms_swing_against_the_legs(skeleton: Skeleton) -> None:
    _, p = positions(generate_gait(skeleton, GaitParams(speed=1.4), duration=3.0), skeleton)
    hips = p[:, skeleton.index("Hips"), 2]
    hand = p[:, skeleton.index("LeftHand"), 2] - hips
    ankle = p[:, skeleton.index("LeftFoot"), 2] - hips
    assert np.corrcoef(hand, ankle)[0, 1] < -0.5
    assert np.ptp(hand) > 0.1


def test_in_place_keeps_the_root_near_the_origin(skeleton: Skeleton) -> None:
    clip = generate_gait(skeleton, GaitParams(speed=1.6, in_place=True), duration=2.0)
    _, p = positions(clip, skeleton)
    hips = p[:, skeleton.index("Hips")]
    assert np.max(np.hypot(hips[:, 0], hips[:, 2])) < 0.05
    assert p[..., 1].min() > -1e-3


def test_other_naming_and_explicit_chains(skeleton: Skeleton) -> None:
    rename = {"UpperLeg": "UpLeg", "LowerLeg": "Leg", "LowerArm": "ForeArm", "UpperArm": "Arm"}
    names = list(skeleton.names)
    for old, new in rename.items():
        names = [n.replace(old, new) for n in names]
    cmu = Skeleton(tuple(names), skeleton.parents, skeleton.rest)
    clip = generate_gait(cmu, GaitParams(speed=1.2), duration=2.0)
    _, p = positions(clip, cmu)
    assert sliding(p[:, cmu.index("LeftFoot")]) < 0.01
    chains = [("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot")]
    same = generate_gait(cmu, GaitParams(speed=1.2), duration=2.0, leg_chains=chains)
    assert np.allclose(positions(same, cmu)[1], p)


def test_scaled_skeleton_and_validation(skeleton: Skeleton) -> None:
    small = humanoid_skeleton(1.2)
    _, p = positions(generate_gait(small, GaitParams(speed=1.0), duration=2.0), small)
    assert sliding(p[:, small.index("RightFoot")]) < 0.01
    with pytest.raises(ValidationError):
        GaitParams(speed=0.0)
    with pytest.raises(ValidationError):
        GaitParams(speed=1.4, stride_length=1.4, cadence=3.0)
    with pytest.raises(ValidationError):
        generate_gait(skeleton, GaitParams(), duration=0.0)
    with pytest.raises(ValidationError):
        generate_gait(skeleton, GaitParams(speed=1.4, stride_length=3.0), duration=1.0)


# --- foot phases and foot skating (issue 15, item 7) ---

CMU_WALK = "tests/data/bvh/cmu_131_01_start_walk_stop.bvh"
EMOTION_NAMES = ["sad", "happy", "angry", "afraid"]


@pytest.fixture(scope="module")
def cmu_skating() -> float:
    """The captured walk's measure (m/s), its ground each foot's lowest toe height."""
    data, _ = read_bvh_in_meters(CMU_WALK)
    return clip_foot_skating(data.skeleton, data.clip, ["LeftToe", "RightToe"], ground="lowest")


def styled(emotion: str, speed: float = 1.4) -> GaitParams:
    """What ``armatura gait --emotion NAME`` generates: the style at intensity 1, the speed kept."""
    params = styled_gait_params(GaitParams(speed=speed), emotion, 1.0)
    return dataclasses.replace(params, speed=speed, cadence=None)


def test_armatura_gait_skates_no_more_than_the_cmu_walk(tmp_path: Path, cmu_skating: float) -> None:
    out, _ = run_gait(tmp_path / "walk.bvh", speed=1.4)  # the job, then its file read back
    data, units = read_bvh_in_meters(out)
    assert units.scale == 1.0
    ours = clip_foot_skating(data.skeleton, data.clip, ["LeftToes", "RightToes"])
    assert ours <= cmu_skating
    lowest = clip_foot_skating(data.skeleton, data.clip, ["LeftToes", "RightToes"], ground="lowest")
    assert lowest <= cmu_skating  # the same ground rule as the capture's
    assert 0.010 < cmu_skating < 0.025  # about 1.8 cm/s, the figure of docs/gait.md


@pytest.mark.parametrize(
    "params",
    [GaitParams(speed=v) for v in (0.8, 1.1, 1.4, 1.7, 2.0)] + [styled(e) for e in EMOTION_NAMES],
    ids=[f"{v} m/s" for v in (0.8, 1.1, 1.4, 1.7, 2.0)] + EMOTION_NAMES,
)
def test_gait_skates_no_more_than_the_cmu_walk(
    skeleton: Skeleton, params: GaitParams, cmu_skating: float
) -> None:
    clip = generate_gait(skeleton, params, duration=4.0)
    assert clip_foot_skating(skeleton, clip) <= cmu_skating
    assert clip_foot_skating(skeleton, clip, ground="lowest") <= cmu_skating
    # nothing below the ground: no joint, no heel, no toe
    t = np.arange(0.0, clip.end + 1e-9, 1.0 / 120.0)
    _, p = positions(clip, skeleton, 120.0)
    heels, toes = heel_and_toe(clip, skeleton, t)
    assert p[..., 1].min() > -1e-3
    assert min(float(h[:, 1].min()) for h in heels) > -1e-3
    assert min(float(q[:, 1].min()) for q in toes) > -1e-3


@pytest.mark.parametrize("speed", [0.8, 1.4, 2.0])
def test_heel_strike_roll_and_toe_off(skeleton: Skeleton, speed: float) -> None:
    clip = generate_gait(skeleton, GaitParams(speed=speed), duration=4.0, fps=240)
    t = np.arange(0.0, clip.end + 1e-9, 1.0 / 240.0)  # at the keys
    heels, toes = heel_and_toe(clip, skeleton, t)
    for heel, toe in zip(heels, toes, strict=True):
        heel_down, toe_down = heel[:, 1] < 1e-4, toe[:, 1] < 1e-4
        # heel strike: the heel lands while the toe is still up (the foot pitched toe up)
        strikes = np.flatnonzero(heel_down[1:] & ~heel_down[:-1]) + 1
        assert strikes.size >= 3
        assert np.all(toe[strikes, 1] > heel[strikes, 1] + 0.02)
        # then the foot rolls flat, and later the heel lifts while the toe stays down
        heel_off = (toe[:, 1] < 1e-9) & (heel[:, 1] > 2e-3)
        assert np.any(toe_down & heel_down) and heel_off.sum() > 10
        speed_toe = np.linalg.norm(np.diff(toe, axis=0), axis=1) / np.diff(t)
        pivot = heel_off[1:] & heel_off[:-1]
        assert np.max(speed_toe[pivot]) < 1e-6  # planted: zero speed during heel off
        # the toe leaves last: it is the last of the foot on the ground before each swing
        toe_offs = np.flatnonzero(toe_down[:-1] & ~toe_down[1:])
        assert np.all(heel[toe_offs, 1] > 0.03)
        # while the heel is down it does not move (it is the pivot of the heel rocker)
        heel_speed = np.linalg.norm(np.diff(heel, axis=0), axis=1) / np.diff(t)
        heel_on = heel[:, 1] < 1e-9
        assert np.max(heel_speed[heel_on[1:] & heel_on[:-1]]) < 1e-6


def test_swing_clearance_is_kept(skeleton: Skeleton) -> None:
    params = GaitParams(speed=1.4, swing_clearance=0.06)
    g = params.resolve(0.9)
    clip = generate_gait(skeleton, params, duration=3.0)
    t = np.arange(0.0, clip.end + 1e-9, 1.0 / 120.0)
    heels, toes = heel_and_toe(clip, skeleton, t)
    # mid-swing of the left foot (its heel strikes at whole cycles): the sole is up by at least
    # the clearance
    phase = (t / g.period) % 1.0
    s = (phase - g.duty_factor) / (1.0 - g.duty_factor)
    mid = (s > 0.3) & (s < 0.7)
    sole = np.minimum(heels[0][:, 1], toes[0][:, 1])
    assert sole[mid].min() > 0.06 - 0.01
    assert sole[mid].min() < 0.06 + g.step_height + 0.01
    with pytest.raises(ValidationError, match="swing_clearance"):
        GaitParams(swing_clearance=-0.01)
    with pytest.raises(ValidationError, match="toe_off_angle"):
        GaitParams(toe_off_angle=2.0)


def test_heel_point_is_under_and_behind_the_ankle(skeleton: Skeleton) -> None:
    heel = heel_point(skeleton, "LeftFoot")
    assert np.allclose(heel, [0.0, -0.05, -0.25 * 0.13])


def test_feet_without_toe_joints(skeleton: Skeleton) -> None:
    # the heel and the toe are the ankle's ground point: the foot lands flat, nothing slides
    keep = [j for j, n in enumerate(skeleton.names) if "Toes" not in n]
    names = tuple(skeleton.names[j] for j in keep)
    parents = np.array([keep.index(int(skeleton.parents[j])) if j else -1 for j in keep])
    offsets = skeleton.rest.translation[keep]
    bare = Skeleton.from_offsets(names, parents.astype(np.int32), offsets)
    clip = generate_gait(bare, GaitParams(speed=1.4), duration=3.0)
    _, p = positions(clip, bare)
    ankle = p[:, bare.index("LeftFoot")]
    assert ankle[:, 1].min() == pytest.approx(0.0, abs=1e-9)  # the lowest joint touches y = 0
    down = ankle[:, 1] < 1e-9
    step = np.linalg.norm(np.diff(ankle, axis=0), axis=1)
    assert down.mean() > 0.4 and np.max(step[down[1:] & down[:-1]]) < 1e-9
    assert p[..., 1].min() > -1e-3
