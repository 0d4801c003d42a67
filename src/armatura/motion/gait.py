"""A parametric walk / run cycle: planted feet in world space, hips over them, two-bone legs.

Each foot alternates stance (fixed on the ground, the body moving over it) and swing (a smooth
arc of ``step_height``); the hips travel at ``speed`` with bounce and sway; both legs are solved
with :func:`armatura.ik.two_bone.two_bone` over all frames in one call each. See ``docs/gait.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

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

__all__ = ["RUN_SPEED", "GaitParams", "ResolvedGait", "generate_gait"]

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


def _foot_track(g: ResolvedGait, t: Float, offset: float) -> tuple[Float, Float]:
    """Forward travel and lift of one foot; ``offset`` the phase of its cycle."""
    u = t / g.period + offset
    n, phase = np.floor(u), u - np.floor(u)
    beta = g.duty_factor
    plant = g.stride_length * (n - offset + beta / 2.0)
    s = np.clip((phase - beta) / (1.0 - beta), 0.0, 1.0)
    stance = phase < beta
    forward = plant + g.stride_length * np.where(stance, 0.0, s * s * (3.0 - 2.0 * s))
    lift = np.where(stance, 0.0, 16.0 * g.step_height * s * s * (1.0 - s) ** 2)
    return forward, lift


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
    the pelvis; it faces +Z with its left at +X; the ground is ``y = 0`` and the lowest rest
    joint of each foot touches it in stance. Returns root translation and joint rotations.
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
    feet = []
    for k, (chain, gr) in enumerate(zip(legs, ground, strict=True)):
        forward, lift = _foot_track(g, t, 0.5 * k)
        ankle = np.broadcast_to(rest_pos[chain[2]], (t.size, 3)).copy()
        ankle[:, 1] += lift - gr
        ankle[:, 2] += forward
        feet.append(ankle)
    # lower the pelvis until every target is comfortably reachable
    reach_limit = 0.985 * np.array(
        [
            np.linalg.norm(rest_pos[c[1]] - rest_pos[c[0]])
            + np.linalg.norm(rest_pos[c[2]] - rest_pos[c[1]])
            for c in legs
        ]
    )
    excess = 0.0
    for chain, ankle, limit in zip(legs, feet, reach_limit, strict=True):
        hip = root_pos + (rest_pos[chain[0]] - rest_pos[root])
        horizontal = np.hypot(hip[:, 0] - ankle[:, 0], hip[:, 2] - ankle[:, 2])
        if np.any(horizontal >= limit):
            raise ValidationError("params: the stride is too long for the legs of this skeleton")
        allowed = np.sqrt(limit**2 - horizontal**2)
        excess = max(excess, float(np.max(hip[:, 1] - ankle[:, 1] - allowed)))
    root_pos[:, 1] -= max(excess, 0.0)
    if params.in_place:
        root_pos[:, 2] = rest_pos[root, 2]
        for ankle in feet:
            ankle[:, 2] -= g.speed * t

    pose = skeleton.rest.broadcast_to((t.size,))
    rot = pose.rotation
    translation = pose.translation
    translation[:, root, :] = root_pos
    _upper_body(skeleton, rot, g, phase_l, arms, legs)
    pose = Pose(translation, rot, pose.scale)
    rest_model = model_rotations(skeleton, skeleton.rest.rotation)
    for chain, ankle in zip(legs, feet, strict=True):
        hip = local_to_model(skeleton, pose)[:, chain[0], :3, 3]
        pole = 0.5 * (hip + ankle) + leg_length * _Z
        result = two_bone(skeleton, pose, chain, ankle, pole=pole)
        rot = pose.rotation.copy()
        rot[:, chain[0], :] = result.rotations_local[:, 0, :]
        rot[:, chain[1], :] = result.rotations_local[:, 1, :]
        # the foot keeps its rest orientation in model space (flat on the ground)
        parent = model_rotations(skeleton, rot)[:, int(skeleton.parents[chain[2]]), :]
        rot[:, chain[2], :] = quat.multiply(quat.conjugate(parent), rest_model[chain[2]])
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
