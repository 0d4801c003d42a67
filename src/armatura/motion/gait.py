"""A parametric walk / run cycle: rolling feet on the ground, hips over them, two-bone legs.

Each foot's cycle (``docs/gait.md``, "Foot phases"): **heel strike** (the heel lands with the
foot pitched toe up by ``heel_strike_angle``), the foot rolls about the heel to **foot flat**
(at 15% of the stance), stands flat, and at **heel off** (60%) pivots about the toe joint,
heel rising, until **toe off** (the end of the stance) at ``toe_off_angle``; the toes stay flat
on the ground while the foot rolls over them. In **swing** the toe rises straight up for the
first 8% of it, a sole point (the toe, then the heel) keeps ``swing_clearance`` (plus a
``step_height`` arc) above the ground, and the heel comes straight down to the next strike.
Nothing on the ground moves: the pivot of each roll is fixed, so the gait scores near zero on
:func:`armatura.motion.skating.foot_skating`. The hips travel at ``speed`` with bounce and
sway; both legs are solved with :func:`armatura.ik.two_bone.two_bone` over all frames in one
call each, then each foot is pitched in model space.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from armatura._checks import Float
from armatura.anim import Channel, Clip, Track
from armatura.errors import ValidationError
from armatura.ik.two_bone import two_bone
from armatura.limits import MAX_FRAMES, check_frames, check_max_frames
from armatura.math import quat
from armatura.motion.gait_params import RUN_SPEED, GaitParams, ResolvedGait
from armatura.motion.humanoid import find_chain, joints_named, model_rotations, pre_rotate
from armatura.skeleton import Pose, Skeleton, local_to_model, model_positions

__all__ = ["RUN_SPEED", "GaitParams", "ResolvedGait", "generate_gait", "heel_point"]

_LEGS = (
    (("LeftUpperLeg", "LeftLowerLeg", "LeftFoot"), ("RightUpperLeg", "RightLowerLeg", "RightFoot")),
    (("LeftUpLeg", "LeftLeg", "LeftFoot"), ("RightUpLeg", "RightLeg", "RightFoot")),
    (("LeftHip", "LeftKnee", "LeftAnkle"), ("RightHip", "RightKnee", "RightAnkle")),
    (("LThigh", "LShin", "LFoot"), ("RThigh", "RShin", "RFoot")),
)
_ARMS = (
    (("LeftUpperArm", "LeftLowerArm", "LeftHand"), ("RightUpperArm", "RightLowerArm", "RightHand")),
    (("LeftArm", "LeftForeArm", "LeftHand"), ("RightArm", "RightForeArm", "RightHand")),
    (("LeftShoulder", "LeftElbow", "LeftWrist"), ("RightShoulder", "RightElbow", "RightWrist")),
    (("LShldr", "LForeArm", "LHand"), ("RShldr", "RForeArm", "RHand")),
)
_X = np.array([1.0, 0.0, 0.0])
_Z = np.array([0.0, 0.0, 1.0])


# the stance, in fractions of it: heel strike at 0, foot flat, heel off, toe off at 1
_FOOT_FLAT = 0.15
_HEEL_OFF = 0.6
# the swing, in fractions of it: the foot lifts (and lands) straight up (down) for the first
# (last) _HOLD_START (_HOLD_END) of it; the pitch turns from toe-off to heel-strike over
# _PITCH; the sole point the swing follows moves from the toe to the heel over _SOLE;
# the clearance rises over the first (falls over the last) _RISE
_HOLD_START, _HOLD_END = 0.12, 0.04
_HOLD_START_RUN = 0.07  # a long running stride cannot wait: the hips would leave the foot
_PITCH = (0.1, 0.8)
_SOLE = (0.25, 0.75)
_RISE = 0.3
_HEEL_BACK = 0.25  # the heel: on the ground, this fraction of the ankle-to-toe length behind


def _ease(x: Float) -> Float:
    """Smootherstep on ``clip(x, 0, 1)``: zero velocity and acceleration at both ends."""
    s = np.clip(x, 0.0, 1.0)
    return s * s * s * (s * (6.0 * s - 15.0) + 10.0)


def _ramp(x: Float, span: tuple[float, float]) -> Float:
    return _ease((x - span[0]) / (span[1] - span[0]))


def _pitch(v: Float, p: Float) -> Float:
    """Offsets ``v (..., 3)`` turned toe up by ``p (...)`` rad (about model +X, by ``-p``)."""
    c, s = np.cos(p), np.sin(p)
    y, z = v[..., 1] * c + v[..., 2] * s, v[..., 2] * c - v[..., 1] * s
    return np.stack([np.broadcast_to(v[..., 0], y.shape), y, z], axis=-1)


class _Foot(NamedTuple):
    """One foot's motion: ankle targets ``(T, 3)``, toe-up pitch ``(T,)`` of the foot and the
    toe-up bend ``(T,)`` of the toes relative to it."""

    ankle: Float
    pitch: Float
    toe_bend: Float


def _foot_motion(
    g: ResolvedGait, t: Float, offset: float, flat: Float, heel: Float, toe: Float
) -> _Foot:
    """Heel strike, foot flat, heel off, toe off and swing of one foot (see the module doc).

    ``flat``: the ankle of the first stance (cycle 0) with the foot flat, model space; ``heel``
    and ``toe``: the sole points as offsets from the ankle at rest. ``offset``: the phase of the
    foot's cycle (its heel strikes at ``t / period + offset`` whole).
    """
    u = t / g.period + offset
    n = np.floor(u)
    phase = u - n
    beta = g.duty_factor
    hs, to = g.heel_strike_angle, g.toe_off_angle
    step = np.array([0.0, 0.0, g.stride_length])
    planted = flat + n[:, None] * step  # this cycle's flat-foot ankle
    w = phase / beta
    # stance: roll about the heel, stand flat, roll about the toe
    rock = hs * (1.0 - _ramp(w, (0.0, _FOOT_FLAT)))
    lift = -to * _ramp(w, (_HEEL_OFF, 1.0))
    pitch = np.where(w < _FOOT_FLAT, rock, lift)
    pivot = np.where((w < _FOOT_FLAT)[:, None], heel, toe)
    stance = planted + pivot - _pitch(pivot, pitch)
    # swing: a sole point (the toe, then the heel) from toe-off to the next heel strike
    s = np.clip((phase - beta) / (1.0 - beta), 0.0, 1.0)
    swing_pitch = -to + (hs + to) * _ramp(s, _PITCH)
    sole = toe + (heel - toe) * _ramp(s, _SOLE)[:, None]
    hold = _HOLD_START_RUN if g.running else _HOLD_START
    forward = np.clip((s - hold) / (1.0 - hold - _HOLD_END), 0.0, 1.0)
    forward = forward * forward * (3.0 - 2.0 * forward)  # smoothstep: the hips lead less
    start, end = planted + toe, planted + step + heel
    height = g.swing_clearance * _ease(s / _RISE) * _ease((1.0 - s) / _RISE)
    height = height + 16.0 * g.step_height * s * s * (1.0 - s) ** 2
    point = start + (end - start) * forward[:, None]
    point[:, 1] += height
    swing = point - _pitch(sole, swing_pitch)
    in_stance = phase < beta
    bend = np.where(in_stance, np.maximum(-pitch, 0.0), to * (1.0 - _ease(s / _RISE)))
    return _Foot(
        np.where(in_stance[:, None], stance, swing), np.where(in_stance, pitch, swing_pitch), bend
    )


def heel_point(skeleton: Skeleton, ankle: int | str) -> Float:
    """The heel the gait lands on, as a point in ``ankle``'s joint frame (so that
    ``model[ankle] @ [*heel, 1]`` is where it is): on the level of the foot's lowest rest
    descendant (the toe), a quarter of the horizontal ankle-to-toe length behind the ankle."""
    joint = skeleton.resolve(ankle)
    model = local_to_model(skeleton)
    _, heel, _ = _foot_points(skeleton, joint, model[:, :3, 3])
    return quat.rotate(quat.conjugate(quat.from_matrix(model[joint, :3, :3])), heel)


def _foot_points(
    skeleton: Skeleton, ankle: int, rest_pos: Float
) -> tuple[int | None, Float, Float]:
    """The toe joint (the lowest of the ankle's descendants; None without one), and the heel
    and toe sole points as offsets from the rest ankle. The heel lies on the toe's level,
    ``_HEEL_BACK`` of the horizontal ankle-to-toe length behind the ankle."""
    below = _subtree(skeleton, ankle)[1:]
    if not below:
        down = np.array([0.0, 0.0, 0.0])
        return None, down, down
    toe_joint = min(below, key=lambda j: (rest_pos[j, 1], -rest_pos[j, 2]))
    toe = rest_pos[toe_joint] - rest_pos[ankle]
    heel = np.array([0.0, toe[1], -_HEEL_BACK * float(np.hypot(toe[0], toe[2]))])
    child = toe_joint if int(skeleton.parents[toe_joint]) == ankle else None
    return child, heel, toe


def generate_gait(
    skeleton: Skeleton,
    params: GaitParams,
    *,
    duration: float,
    fps: float = 60,
    leg_chains: Sequence[Sequence[int | str]] | None = None,
    arm_chains: Sequence[Sequence[int | str]] | None = None,
    name: str = "gait",
    max_frames: int = MAX_FRAMES,
) -> Clip:
    """A walk (or run, above :data:`RUN_SPEED`) of ``duration`` s keyed at ``fps``.

    ``leg_chains``: (left, right) ``(hip, knee, ankle)`` joints; ``arm_chains``: (left, right)
    ``(shoulder, elbow, wrist)``; both auto-detected from common names. The skeleton's root is
    the pelvis; it faces +Z with its left at +X; the ground is ``y = 0``; the toe of each foot
    (the lowest of the ankle's rest descendants) and its heel (on the toe's level, a quarter
    of the ankle-to-toe length behind the ankle: :func:`heel_point`) touch it in stance.
    Returns root translation and joint rotations.
    ValidationError, before anything is allocated, for more than ``max_frames`` frames
    (:mod:`armatura.limits`).
    """
    max_frames = check_max_frames(max_frames)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ValidationError(f"duration: expected a positive number, got {duration}")
    if not np.isfinite(fps) or fps <= 0.0:
        raise ValidationError(f"fps: expected a positive number, got {fps}")
    check_frames(duration, fps, name="frames", max_frames=max_frames)  # before any allocation
    legs = [tuple(skeleton.resolve(j) for j in c) for c in leg_chains] if leg_chains else None
    if legs is None:
        legs = _detect(skeleton, _LEGS)
    arms = [tuple(skeleton.resolve(j) for j in c) for c in arm_chains] if arm_chains else None
    if arms is None:
        try:
            arms = _detect(skeleton, _ARMS)
        except ValidationError:
            arms = []
    if len(legs) != 2 or any(len(c) != 3 for c in legs):
        raise ValidationError("leg_chains: expected two (hip, knee, ankle) chains")
    root = int(skeleton.roots[0])
    rest_pos = local_to_model(skeleton)[:, :3, 3]
    ground = [min(rest_pos[j, 1] for j in _subtree(skeleton, c[2])) for c in legs]
    leg_length = float(np.mean([rest_pos[c[0], 1] - g for c, g in zip(legs, ground, strict=True)]))
    g = params.resolve(leg_length)

    count = max(round(duration * fps), 1)
    t = np.arange(count + 1) / fps
    phase_l = t / g.period - g.duty_factor / 2.0  # 0 at left mid-stance
    wave2 = np.cos(4.0 * np.pi * phase_l)
    root_pos = np.broadcast_to(rest_pos[root], (t.size, 3)).copy()
    root_pos[:, 1] += -min(ground) + (-g.bounce if g.running else g.bounce) * wave2
    root_pos[:, 1] -= abs(g.bounce)
    root_pos[:, 0] += g.sway * np.cos(2.0 * np.pi * phase_l)
    root_pos[:, 2] += g.speed * t
    feet, toes = [], []
    for k, (chain, gr) in enumerate(zip(legs, ground, strict=True)):
        toe_joint, heel, toe = _foot_points(skeleton, chain[2], rest_pos)
        # the hips pass over the middle of the ankle's stance travel at mid-stance
        travel = heel - _pitch(heel, np.array(g.heel_strike_angle))
        travel += toe - _pitch(toe, np.array(-g.toe_off_angle))
        flat = rest_pos[chain[2]] - np.array([0.0, gr, 0.0])
        flat[2] += g.stride_length * (g.duty_factor / 2.0 - 0.5 * k) - 0.5 * travel[2]
        feet.append(_foot_motion(g, t, 0.5 * k, flat, heel, toe))
        toes.append(toe_joint)
    # lower the pelvis until every target is comfortably reachable
    reach_limit = 0.985 * np.array(
        [
            np.linalg.norm(rest_pos[c[1]] - rest_pos[c[0]])
            + np.linalg.norm(rest_pos[c[2]] - rest_pos[c[1]])
            for c in legs
        ]
    )
    excess = 0.0
    for chain, foot, limit in zip(legs, feet, reach_limit, strict=True):
        ankle = foot.ankle
        hip = root_pos + (rest_pos[chain[0]] - rest_pos[root])
        horizontal = np.hypot(hip[:, 0] - ankle[:, 0], hip[:, 2] - ankle[:, 2])
        if np.any(horizontal >= limit):
            raise ValidationError("params: the stride is too long for the legs of this skeleton")
        allowed = np.sqrt(limit**2 - horizontal**2)
        excess = max(excess, float(np.max(hip[:, 1] - ankle[:, 1] - allowed)))
    root_pos[:, 1] -= max(excess, 0.0)
    if params.in_place:
        root_pos[:, 2] = rest_pos[root, 2]
        for foot in feet:
            foot.ankle[:, 2] -= g.speed * t

    pose = skeleton.rest.broadcast_to((t.size,))
    rot = pose.rotation
    translation = pose.translation
    translation[:, root, :] = root_pos
    _upper_body(skeleton, rot, g, phase_l, arms, legs)
    pose = Pose(translation, rot, pose.scale)
    rest_model = model_rotations(skeleton, skeleton.rest.rotation)
    for chain, foot, toe_joint in zip(legs, feet, toes, strict=True):
        hip = local_to_model(skeleton, pose)[:, chain[0], :3, 3]
        pole = 0.5 * (hip + foot.ankle) + leg_length * _Z
        result = two_bone(skeleton, pose, chain, foot.ankle, pole=pole)
        rot = pose.rotation.copy()
        rot[:, chain[0], :] = result.rotations_local[:, 0, :]
        rot[:, chain[1], :] = result.rotations_local[:, 1, :]
        # the foot: its rest orientation in model space, pitched toe up by foot.pitch
        pitched = quat.multiply(quat.from_axis_angle(_X, -foot.pitch), rest_model[chain[2]])
        parent = model_rotations(skeleton, rot)[:, int(skeleton.parents[chain[2]]), :]
        rot[:, chain[2], :] = quat.multiply(quat.conjugate(parent), pitched)
        if toe_joint is not None:  # the toes bend up against the foot while it rolls over them
            toes_model = quat.multiply(
                quat.from_axis_angle(_X, -(foot.pitch + foot.toe_bend)), rest_model[toe_joint]
            )
            rot[:, toe_joint, :] = quat.multiply(quat.conjugate(pitched), toes_model)
        pose = Pose(pose.translation, rot, pose.scale)
    return _to_clip(skeleton, pose, t, root, name)


def _detect(
    skeleton: Skeleton, table: tuple[tuple[tuple[str, str, str], ...], ...]
) -> list[tuple[int, ...]]:
    left = find_chain(skeleton, [row[0] for row in table])
    right = find_chain(skeleton, [row[1] for row in table])
    return [left, right]


def _subtree(skeleton: Skeleton, joint: int) -> list[int]:
    out = [joint]
    for j in range(joint + 1, len(skeleton)):
        if int(skeleton.parents[j]) in out:
            out.append(j)
    return out


def _upper_body(
    skeleton: Skeleton,
    rot: Float,
    g: ResolvedGait,
    phase_l: Float,
    arms: Sequence[tuple[int, ...]],
    legs: Sequence[tuple[int, ...]],
) -> None:
    """Torso lean, head flexion, shoulder raise and arm swing, in place on ``rot (T, J, 4)``."""
    ones = np.ones_like(phase_l)
    rest_x = model_positions(skeleton)[:, 0]  # the left side is +X
    used = {j for c in [*arms, *legs] for j in c}
    spine = [j for j in joints_named(skeleton, "spine", "chest") if j not in used]
    for j in spine:
        pre_rotate(skeleton, rot, j, _X, g.torso_lean / max(len(spine), 1) * ones)
    for j in joints_named(skeleton, "neck"):
        pre_rotate(skeleton, rot, j, _X, -0.4 * g.torso_lean * ones)
    for j in joints_named(skeleton, "head"):
        pre_rotate(skeleton, rot, j, _X, g.head_flexion * ones)
    for j in joints_named(skeleton, "shoulder", "clavicle"):
        if j not in used:
            side = 1.0 if rest_x[j] >= 0.0 else -1.0
            pre_rotate(skeleton, rot, j, _Z, side * g.shoulder_raise * ones)
    for k, chain in enumerate(arms):
        # the arm opposite a leg swings with it: left arm forward while the left leg is back
        forward = g.arm_swing * np.sin(2.0 * np.pi * (phase_l + 0.5 * k))
        pre_rotate(skeleton, rot, chain[0], _X, -forward)
        pre_rotate(skeleton, rot, chain[1], _X, -(0.25 + 0.6 * np.maximum(forward, 0.0)))


def _to_clip(skeleton: Skeleton, pose: Pose, t: Float, root: int, name: str) -> Clip:
    channels = [Channel(skeleton.names[root], "translation", Track(t, pose.translation[:, root]))]
    for j, joint in enumerate(skeleton.names):
        if not np.allclose(pose.rotation[:, j], skeleton.rest.rotation[j], atol=1e-12):
            channels.append(Channel(joint, "rotation", Track(t, pose.rotation[:, j])))
    return Clip(name, tuple(channels))
