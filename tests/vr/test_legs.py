"""The three-point solver's legs: stance, crouch, the knee's hinge, the floor.

References: plain per-frame computations written here (joint heights, ankle distances, knee
angles from the solved model positions), the rig's rest pose (hip joints, leg lengths),
closed forms (the knee hinge ``axis x lateral``; ``sqrt(least^2 - h^2)``), and the live
avatar stepping the same frames.
"""

from __future__ import annotations

import numpy as np

from armatura.math import quat
from armatura.motion.humanoid import humanoid_skeleton
from armatura.skeleton import local_to_model
from armatura.vr.live import LiveAvatar
from armatura.vr.locomotion import StepParams, plan_footsteps, sit_forward
from armatura.vr.rig import rig_from_skeleton
from armatura.vr.solver import SolverParams, solve
from armatura.vr.solver_limbs import knee_pole, unfold
from armatura.vr.trace import Trace

SKELETON = humanoid_skeleton(1.7)
RIG = rig_from_skeleton(SKELETON)
REST = local_to_model(SKELETON)


def _trace(head_drop: np.ndarray, forward: np.ndarray | None = None, fps: float = 90.0) -> Trace:
    """The rest pose's head and wrists as devices, lowered by ``head_drop (T,)`` (the wrists
    by half of it) and moved along +Z by ``forward (T,)`` (the rest rotations held)."""
    count = head_drop.size
    joints = [RIG.head, RIG.left.hand, RIG.right.hand]
    pos = np.broadcast_to(REST[joints, :3, 3], (count, 3, 3)).copy()
    pos[..., 1] -= head_drop[:, None] * np.array([1.0, 0.5, 0.5])
    if forward is not None:
        pos[..., 2] += forward[:, None]
    rot = np.broadcast_to(quat.from_matrix(REST[joints, :3, :3]), (count, 3, 4)).copy()
    return Trace(np.arange(count) / fps, pos, rot, np.ones((count, 3), dtype=bool))


def _knee_flexion(model: np.ndarray) -> np.ndarray:
    """180 degrees minus the angle at each knee ``(T, 2)``, degrees."""
    p = model[..., :3, 3]
    out = []
    for limb in RIG.limbs:
        a = p[:, limb.thigh] - p[:, limb.shin]
        b = p[:, limb.foot] - p[:, limb.shin]
        cos = np.sum(a * b, -1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
        out.append(180.0 - np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    return np.stack(out, -1)


def test_standing_ankles_stand_under_the_hips() -> None:
    """Standing still: the ankles are the hip joints' distance apart (the rest pose's splay
    is no stance), within 1 cm."""
    out = solve(RIG, _trace(np.zeros(90)))
    p = out.model[..., :3, 3]
    hips = np.linalg.norm(REST[RIG.left.thigh, :3, 3] - REST[RIG.right.thigh, :3, 3])
    ankles = np.linalg.norm(p[:, RIG.left.foot] - p[:, RIG.right.foot], axis=-1)
    assert np.all(np.abs(ankles - hips) < 0.01)


def test_deep_crouch_to_sitting_keeps_every_joint_above_the_floor() -> None:
    """The head goes down from standing to 0.5 m above the floor (sitting on it) and back:
    no joint ever below the floor, the knees bend (up to a fold), no joint jumps, and the
    live avatar gives the same poses."""
    t = np.arange(540) / 90.0
    head_y = REST[RIG.head, 1, 3]
    drop = (head_y - 0.5) * np.sin(np.pi * t / t[-1]) ** 2
    trace = _trace(drop)
    out = solve(RIG, trace)
    p = out.model[..., :3, 3]
    named = [j for j, n in enumerate(SKELETON.names) if not n.endswith("_End")]
    assert p[:, named, 1].min() >= -1e-9
    assert _knee_flexion(out.model).max() > 90.0
    steps = np.linalg.norm(np.diff(p[:, named], axis=0), axis=-1)
    # a fast step, not a flip (a knee flipping about the hip-ankle line moves by twice its
    # distance from it, tens of centimetres); the captures' own largest steps are 6-8 cm
    assert steps.max() < 0.08
    live = LiveAvatar(RIG)
    for k in range(t.size):
        pose = live.update(t[k], trace.positions[k], trace.rotations[k], trace.valid[k])
        np.testing.assert_allclose(pose.rotation, out.pose.rotation[k], atol=1e-9)
        np.testing.assert_allclose(pose.translation, out.pose.translation[k], atol=1e-9)


def test_crouch_leans_the_trunk_and_keeps_the_head() -> None:
    """A head 30 cm below standing: the hips-to-head line tilts forward more than standing
    (the trunk takes part of the squat) and the head stays where the headset is."""
    trace = _trace(np.linspace(0.0, 0.3, 180))
    out = solve(RIG, trace)
    p = out.model[..., :3, 3]
    up = p[:, RIG.head] - p[:, RIG.pelvis]
    tilt = np.degrees(np.arccos(up[:, 1] / np.linalg.norm(up, axis=-1)))
    assert tilt[-1] > tilt[0] + 10.0
    assert up[-1, 2] > up[0, 2]  # forward (+Z), not back
    np.testing.assert_allclose(p[:, RIG.head], trace.positions[:, 0], atol=1e-9)
    flat = solve(RIG, trace, params=SolverParams(squat_lean=0.0))
    up_flat = flat.model[-1, RIG.head, :3, 3] - flat.model[-1, RIG.pelvis, :3, 3]
    assert np.degrees(np.arccos(up_flat[1] / np.linalg.norm(up_flat))) < tilt[-1] - 5.0


def test_knee_flexes_while_walking() -> None:
    """Walking forward at 1.2 m/s with a 3 cm head bob: the knees bend (the planted ankle
    above its rest height), on average more than 5 degrees, and never flip."""
    t = np.arange(360) / 90.0
    forward = 1.2 * np.maximum(t - 0.5, 0.0)
    bob = 0.03 + 0.015 * np.cos(2 * np.pi * 1.8 * t)
    out = solve(RIG, _trace(bob, forward))
    assert _knee_flexion(out.model)[90:].mean() > 5.0
    # each ankle passes under its hip every step: the knee stays in front of the hip-ankle
    # line (walking along +Z) wherever the leg is bent, never flipping behind it
    p = out.model[..., :3, 3]
    for limb in RIG.limbs:
        w, a = p[:, limb.shin] - p[:, limb.thigh], p[:, limb.foot] - p[:, limb.thigh]
        off = w - (np.sum(w * a, -1) / np.sum(a * a, -1))[:, None] * a
        bent = np.linalg.norm(off, axis=-1) > 1e-3
        assert bent[90:].mean() > 0.9 and np.all(off[bent, 2] > 0.0)


def test_knee_hinge_is_continuous_as_the_ankle_passes_under_the_hip() -> None:
    """The ankle swept on a circle about the hip in the sagittal plane, from in front
    (kicked forward) through under the hip to behind: the bend direction is the hinge's
    closed form ``axis x lateral`` (up in front, forward below, down behind) and turns by no
    more than the sweep's own step."""
    angle = np.linspace(-1.3, 1.3, 261)  # 0: the ankle straight below the hip
    hip = np.zeros((angle.size, 3))
    hip[:, 1] = 0.9
    u = np.stack([np.zeros_like(angle), -np.cos(angle), np.sin(angle)], -1)  # +: forward
    ankle = hip + 0.8 * u
    forward = np.broadcast_to([0.0, 0.0, 1.0], (angle.size, 3)).copy()
    heading = np.broadcast_to(quat.identity(), (angle.size, 4)).copy()
    bend = knee_pole(hip, ankle, forward, heading, 0.85)
    lateral = np.array([1.0, 0.0, 0.0])
    want = np.cross(u, lateral)
    np.testing.assert_allclose(bend, want, atol=2e-3)
    np.testing.assert_allclose(bend[130], [0.0, 0.0, 1.0], atol=2e-3)
    turn = np.arccos(np.clip(np.sum(bend[1:] * bend[:-1], -1), -1.0, 1.0))
    assert turn.max() < 1.5 * (angle[1] - angle[0])


def test_knee_hinge_turns_up_as_the_hips_come_down() -> None:
    """Hips at the ankle's height (sitting on the floor), the foot far behind: the hinge
    alone would point the knee down through the floor; the direction turns up."""
    hip = np.array([[0.0, 0.1, 0.0]])
    ankle = np.array([[0.0, 0.1, -0.5]])
    forward = np.array([[0.0, 0.0, 1.0]])
    bend = knee_pole(hip, ankle, forward, quat.identity()[None], 0.85)
    assert bend[0, 1] > 0.8
    assert abs(np.dot(bend[0], [0.0, 0.0, -1.0])) < 1e-9


def test_sitting_moves_the_feet_forward() -> None:
    """``sit_forward`` is ``sqrt(least^2 - h^2)`` below ``least`` and 0 above; the planner
    puts the desired feet that far ahead of a low pelvis."""
    h = np.array([-0.1, 0.0, 0.2, 0.4, 0.6])
    np.testing.assert_allclose(sit_forward(h, 0.4), [0.4, 0.4, np.sqrt(0.12), 0.0, 0.0])
    t = np.arange(300) / 90.0
    pelvis = np.zeros((t.size, 3))
    pelvis[:, 1] = 0.2
    offsets = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]])
    fs = plan_footsteps(t, pelvis, np.zeros(t.size), ankle_offsets=offsets, ankle_height=0.07,
                        hip_height=-0.05, least_reach=0.4)  # fmt: skip
    h = 0.2 - 0.05 - 0.07
    np.testing.assert_allclose(fs.positions[-1, :, 2], np.sqrt(0.4**2 - h**2), atol=1e-9)
    np.testing.assert_allclose(fs.positions[-1, :, 0], [0.1, -0.1], atol=1e-9)


def test_a_weight_shift_is_no_step() -> None:
    """The pelvis sways sideways by the feet's half width and back, twice (a weight shift
    over each foot): with the default lateral support no foot steps; with the plain distance
    (``lateral_support=0``) they do."""
    t = np.arange(360) / 90.0
    pelvis = np.zeros((t.size, 3))
    pelvis[:, 0] = 0.1 * np.sin(2 * np.pi * 0.5 * t)
    offsets = np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]])
    args = {"ankle_offsets": offsets, "ankle_height": 0.07}
    fs = plan_footsteps(t, pelvis, np.zeros(t.size), **args)  # type: ignore[arg-type]
    assert fs.planted.all()
    plain = plan_footsteps(t, pelvis, np.zeros(t.size), params=StepParams(lateral_support=0.0),
                           **args)  # type: ignore[arg-type]  # fmt: skip
    assert not plain.planted.all()


def test_unfold_keeps_the_ankle_its_least_reach_from_the_hip() -> None:
    """``unfold``: an ankle nearer the hip than ``least`` moves forward along the foot to
    exactly ``least`` (closed form ``sqrt(least^2 - y^2)`` straight below); farther ones stay."""
    hip = np.zeros((2, 3))
    ankle = np.array([[0.0, -0.1, 0.0], [0.0, -0.5, 0.0]])
    forward = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    out = unfold(hip, ankle, forward, 0.3)
    np.testing.assert_allclose(out[0], [0.0, -0.1, np.sqrt(0.09 - 0.01)], atol=1e-12)
    np.testing.assert_allclose(out[1], ankle[1], atol=0.0)


def test_leg_params_rejected() -> None:
    """The legs' parameters: fractions in [0, 1], the onset and the lean limit >= 0, and
    ``StepParams.lateral_support`` >= 0; each a one-line error naming it."""
    import pytest

    from armatura.errors import ValidationError

    for name, value in (("squat_lean", 1.5), ("sit_reach", -0.1), ("fold_reach", 2.0),
                        ("crouch_onset", -0.1), ("max_lean", -1.0)):  # fmt: skip
        with pytest.raises(ValidationError, match=name):
            SolverParams(**{name: value})  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="lateral_support"):
        StepParams(lateral_support=-1.0)
