"""Retargeting against closed forms (scaled copies, re-axed rest poses, T- vs A-pose arms) and
real captures (CMU walk, the Boxing_Toes skeleton): round trips, skating, gait kept."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from armatura.anim import sample
from armatura.anim.record import record
from armatura.app.units import read_bvh_in_meters
from armatura.capture import (
    character_height,
    contact_intervals,
    find_contacts,
    foot_strikes,
    gait_features,
    kept,
    leg_length,
    naive_retarget,
    neutral_body,
    pin_goals,
    plant,
    retarget,
    retarget_map,
    round_trip_error,
    transfer,
)
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.motion import humanoid_skeleton
from armatura.motion.skating import clip_foot_skating
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.bone_map import find_bone_map

DATA = Path(__file__).parents[1] / "data" / "bvh"
WALK = DATA / "cmu_131_01_start_walk_stop.bvh"
BOXING = DATA / "Boxing_Toes.bvh"


def _read(path: Path):  # type: ignore[no-untyped-def]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_bvh_in_meters(path)[0]


@pytest.fixture(scope="module")
def walk():  # type: ignore[no-untyped-def]
    data = _read(WALK)
    times = np.arange(data.frame_count) * data.frame_time
    return data.skeleton, sample(data.clip, data.skeleton, times), times


def _random_pose(skeleton: Skeleton, frames: int, seed: int = 0) -> Pose:
    rng = np.random.default_rng(seed)
    rest = skeleton.rest.broadcast_to((frames,))
    turn = quat.from_rotvec(rng.normal(scale=0.4, size=(frames, len(skeleton), 3)))
    rotation = quat.multiply(rest.rotation, turn)
    translation = rest.translation.copy()
    translation[:, 0] += rng.normal(scale=0.3, size=(frames, 3))
    return Pose(translation, rotation, rest.scale.copy())


def _reaxed(skeleton: Skeleton, seed: int = 1) -> Skeleton:
    """The same figure (same rest model positions) with every joint's local axes turned."""
    rng = np.random.default_rng(seed)
    model = local_to_model(skeleton)
    turn = quat.as_matrix(quat.from_rotvec(rng.normal(size=(len(skeleton), 3))))
    turned = model.copy()
    turned[:, :3, :3] = model[:, :3, :3] @ turn
    from armatura.skeleton import model_to_local

    return Skeleton(skeleton.names, skeleton.parents, model_to_local(skeleton, turned))


def _positions(skeleton: Skeleton, pose: Pose) -> np.ndarray:
    return local_to_model(skeleton, pose)[..., :3, 3]


def test_retarget_onto_itself_is_the_identity() -> None:
    s = humanoid_skeleton()
    pose = _random_pose(s, 5)
    bones = find_bone_map(s)
    out = retarget(retarget_map(bones, bones), pose)
    np.testing.assert_allclose(_positions(s, out), _positions(s, pose), atol=1e-9)


def test_differing_local_axes_give_the_same_motion() -> None:
    """A target whose joints' local axes are all turned moves its joints exactly where the
    plain target's go (the retarget works in model space)."""
    s = humanoid_skeleton()
    t = _reaxed(s)
    np.testing.assert_allclose(_positions(t, t.rest), _positions(s, s.rest), atol=1e-12)
    pose = _random_pose(s, 6)
    bones = find_bone_map(s)
    plain = retarget(retarget_map(bones, find_bone_map(s)), pose)
    turned = retarget(retarget_map(bones, find_bone_map(t)), pose)
    np.testing.assert_allclose(_positions(t, turned), _positions(s, plain), atol=1e-9)


def test_scaled_target_moves_scaled() -> None:
    """A copy of the source twice the size: every joint twice as far from the origin."""
    s = humanoid_skeleton(1.75)
    big = humanoid_skeleton(3.5)
    bones_s, bones_b = find_bone_map(s), find_bone_map(big)
    mapping = retarget_map(bones_s, bones_b)
    assert mapping.scale == pytest.approx(2.0)
    assert leg_length(bones_b) == pytest.approx(2 * leg_length(bones_s))
    pose = _random_pose(s, 4)
    np.testing.assert_allclose(
        _positions(big, retarget(mapping, pose)), 2 * _positions(s, pose), atol=1e-9
    )


def _t_pose() -> Skeleton:
    """The humanoid with its arms straight out sideways."""
    s = humanoid_skeleton()
    t = s.rest.translation.copy()
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        for name in ("LowerArm", "Hand"):
            j = s.index(side + name)
            length = np.linalg.norm(t[j])
            t[j] = (sign * length, 0.0, 0.0)
    return Skeleton(s.names, s.parents, Pose.from_arrays(t))


def test_t_pose_source_drives_an_a_pose_target() -> None:
    """Source in T-pose, target arms down: at the source's rest the target's arms point
    sideways as the source's do; an arm lowered by the source points where the source's does."""
    src, tgt = _t_pose(), humanoid_skeleton()
    mapping = retarget_map(find_bone_map(src), find_bone_map(tgt))
    rest = src.rest.broadcast_to((1,))
    lowered = rest.rotation.copy()
    j = src.index("LeftUpperArm")
    lowered[0, j] = quat.from_axis_angle([0.0, 0.0, 1.0], -0.7)
    poses = Pose(
        np.concatenate([rest.translation] * 2),
        np.concatenate([rest.rotation, lowered]),
        np.concatenate([rest.scale] * 2),
    )
    ps, pt = _positions(src, poses), _positions(tgt, retarget(mapping, poses))
    for side in ("Left", "Right"):
        a, b = src.index(side + "UpperArm"), src.index(side + "LowerArm")
        ds = ps[:, b] - ps[:, a]
        dt = pt[:, tgt.index(side + "LowerArm")] - pt[:, tgt.index(side + "UpperArm")]
        cos = np.sum(ds * dt, -1) / np.linalg.norm(ds, axis=-1) / np.linalg.norm(dt, axis=-1)
        np.testing.assert_allclose(cos, 1.0, atol=1e-9)
    assert abs(ps[0, src.index("LeftLowerArm"), 1] - ps[0, src.index("LeftUpperArm"), 1]) < 1e-9


def test_unmapped_joints_keep_their_rest() -> None:
    s = humanoid_skeleton()
    names = (*s.names, "Prop")
    parents = np.append(s.parents, s.index("RightToes")).astype(np.int32)
    rest = Pose(
        np.concatenate([s.rest.translation, [[0.0, -0.1, 0.0]]]),
        np.concatenate([s.rest.rotation, [quat.from_axis_angle([1.0, 0.0, 0.0], 0.3)]]),
        np.ones((len(names), 3)),
    )
    t = Skeleton(names, parents, rest)
    out = retarget(retarget_map(find_bone_map(s), find_bone_map(t)), _random_pose(s, 3))
    np.testing.assert_allclose(out.rotation[:, -1], np.broadcast_to(rest.rotation[-1], (3, 4)))
    np.testing.assert_allclose(
        out.translation[:, -1], np.broadcast_to(rest.translation[-1], (3, 3))
    )


def test_retarget_rejects_bad_input() -> None:
    s = humanoid_skeleton()
    bones = find_bone_map(s)
    mapping = retarget_map(bones, bones)
    with pytest.raises(ValidationError, match="pose: expected a Pose of the source's 21"):
        retarget(mapping, Pose.identity(5))
    with pytest.raises(ValidationError, match="mapping: expected a RetargetMap"):
        retarget("map", s.rest)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="source: expected a BoneMap"):
        retarget_map(s, bones)  # type: ignore[arg-type]


@pytest.mark.parametrize("target", ["boxing", "neutral"])
def test_cmu_walk_round_trip_under_1e3(walk, target: str) -> None:  # type: ignore[no-untyped-def]
    """Source -> target -> source on the CMU walk: height-normalised MSE (Aberman et al. 2020)
    well under 1e-3, over the roles and over every joint (the unmapped ones return at rest);
    the error computed here, frame by frame, from the positions."""
    skeleton, pose, _ = walk
    other = _read(BOXING).skeleton if target == "boxing" else neutral_body()
    mapping = retarget_map(find_bone_map(skeleton), find_bone_map(other))
    back = retarget(retarget_map(mapping.target, mapping.source), retarget(mapping, pose))
    a, b = _positions(skeleton, pose), _positions(skeleton, back)
    height = float(np.ptp(local_to_model(skeleton)[:, 1, 3]))
    assert character_height(skeleton) == pytest.approx(height)
    mse = np.mean([np.sum((a[f] - b[f]) ** 2) / a.shape[1] for f in range(a.shape[0])])
    assert mse / height**2 < 1e-3
    assert round_trip_error(mapping, pose, joints="all") == pytest.approx(mse / height**2)
    assert round_trip_error(mapping, pose) < 1e-4
    naive = naive_retarget(mapping, pose)
    naive_back = naive_retarget(retarget_map(mapping.target, mapping.source), naive)
    naive_mse = np.mean(np.sum((a - _positions(skeleton, naive_back)) ** 2, -1)) / height**2
    assert naive_mse > mse  # the baseline loses more


def test_cmu_walk_on_boxing_skates_no_more_than_the_source(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, pose, times = walk
    box = _read(BOXING).skeleton
    mapping = retarget_map(find_bone_map(skeleton), find_bone_map(box))
    moved = transfer(mapping, pose, times)
    source = clip_foot_skating(skeleton, record("s", skeleton, times, pose), ground="lowest")
    target = clip_foot_skating(box, record("t", box, times, moved.pose), ground="lowest")
    unplanted = clip_foot_skating(box, record("u", box, times, moved.unplanted), ground="lowest")
    assert target <= source
    assert target < unplanted  # the planting is what keeps it down
    assert {"leftFoot", "rightFoot", "leftToes", "rightToes"} <= set(moved.contacts)


def test_anonymous_body_keeps_the_gait(walk) -> None:  # type: ignore[no-untyped-def]
    skeleton, pose, times = walk
    body = neutral_body()
    assert character_height(body) == pytest.approx(1.70)
    p = local_to_model(body)[:, :3, 3]
    assert p[body.index("LeftUpperLeg"), 1] == pytest.approx(0.530 * 1.70)
    assert p[body.index("LeftUpperArm"), 1] == pytest.approx(0.818 * 1.70)
    assert p[body.index("LeftToes"), 1] == pytest.approx(0.0, abs=1e-12)
    bones_s, bones_t = find_bone_map(skeleton), find_bone_map(body)
    moved = transfer(retarget_map(bones_s, bones_t), pose, times)
    here, there = _positions(skeleton, pose), _positions(body, moved.pose)
    events = foot_strikes(bones_s, here, times)
    before = gait_features(bones_s, here, times, strikes=events)
    share = kept(before, gait_features(bones_t, there, times, strikes=events))
    assert 80 < before.cadence < 130  # steps/min of a walk
    assert share["cadence"] == 1.0  # the retarget does not retime
    assert abs(share["arm_swing"] - 1) < 0.05
    assert abs(share["stride"] - 1) < 0.05
    assert abs(share["trunk_lean_difference"]) < 3.0
    alone = gait_features(bones_t, there, times)  # the target's own strikes
    assert abs(alone.cadence / before.cadence - 1) < 0.1


def test_find_contacts_closed_form() -> None:
    """A joint down and still for 0.5 s, lifted, down again: two contacts; a one-frame
    flicker is filled, a 0.05 s touch dropped."""
    times = np.arange(200) / 100.0
    y = np.full(200, 0.3)
    y[20:70] = 0.0
    y[120:180] = 0.01
    y[150] = 0.3  # a flicker inside the second contact
    y[100:105] = 0.0  # a touch too short
    p = np.stack([np.zeros(200), y, np.zeros(200)], -1)[:, None]
    mask = find_contacts(p, times)[:, 0]
    np.testing.assert_array_equal(contact_intervals(mask), [[20, 69], [120, 179]])
    with pytest.raises(ValidationError, match="times: expected strictly increasing"):
        find_contacts(p, times[::-1])
    with pytest.raises(ValidationError, match="positions: expected shape"):
        find_contacts(np.zeros((1, 1, 3)), [0.0])


def test_pin_goals_ramp() -> None:
    times = np.arange(100) / 100.0
    track = np.stack([times, np.zeros(100), np.zeros(100)], -1)
    mask = (times >= 0.4) & (times <= 0.6)
    goal, w = pin_goals(track, times, mask, blend=0.1)
    pin = track[mask].mean(axis=0)
    np.testing.assert_allclose(goal[mask], np.broadcast_to(pin, (mask.sum(), 3)))
    np.testing.assert_allclose(w[35], 0.5, atol=1e-9)  # halfway into the fade-in
    assert w[29] == 0.0 and w[71] == 0.0
    np.testing.assert_allclose(goal[:25], track[:25])


def test_plant_holds_a_sliding_foot() -> None:
    """The humanoid's hips slide forward while the left foot is in contact: planted, the
    ankle stays on the contact's mean position, the knee bends, the bones keep their length."""
    s = humanoid_skeleton()
    bones = find_bone_map(s)
    times = np.arange(30) / 30.0
    pose = s.rest.broadcast_to((30,))
    translation = pose.translation.copy()
    translation[:, 0, 2] += 0.2 * times  # hips forward 0.2 m/s
    translation[:, 0, 1] -= 0.1  # crouched, so the leg can reach the pin
    rotation = pose.rotation.copy()
    rotation[:, bones["leftLowerLeg"]] = quat.from_axis_angle([1.0, 0.0, 0.0], 0.8)  # a knee
    pose = Pose(translation, rotation, pose.scale.copy())
    mask = np.ones(30, dtype=bool)
    out = plant(bones, pose, times, {"leftFoot": mask})
    ankle = _positions(s, out)[:, bones["leftFoot"]]
    expected = _positions(s, pose)[:, bones["leftFoot"]].mean(axis=0)
    np.testing.assert_allclose(ankle, np.broadcast_to(expected, (30, 3)), atol=1e-6)
    sliding = _positions(s, pose)[:, bones["leftFoot"]]
    assert np.ptp(sliding[:, 2]) > 0.15  # unplanted, it slides with the hips
    with pytest.raises(ValidationError, match="contacts: expected roles"):
        plant(bones, pose, times, {"head": mask})


def test_pin_goals_follow_a_dragged_joint() -> None:
    """With ``follow``, a pin moves as the source joint does about its mean over the contact:
    ``goal = mean(fk - follow) + follow`` inside."""
    times = np.arange(50) / 50.0
    fk = np.stack([2 * times, np.zeros(50), np.zeros(50)], -1)
    drag = np.stack([0.5 * times, np.zeros(50), np.ones(50)], -1)
    mask = np.ones(50, dtype=bool)
    goal, w = pin_goals(fk, times, mask, follow=drag)
    np.testing.assert_allclose(goal, (fk - drag).mean(axis=0) + drag, atol=1e-12)
    np.testing.assert_allclose(w, 1.0)
    with pytest.raises(ValidationError, match="follow: expected shape"):
        pin_goals(fk, times, mask, follow=drag[:3])
