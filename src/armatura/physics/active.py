"""The active ragdoll: joint servos and body pins that follow a clip, and hits that knock it.

:func:`active_ragdoll` starts the ragdoll in the clip's pose and velocity at ``at`` (as
:func:`~armatura.physics.passive_ragdoll` does: velocities capped, joints moved into their
ranges) and drives it toward the clip for ``duration`` seconds with two kinds of muscle, in
the manner of PuppetMaster:

- **servos**: a PD torque on every joint dof toward the clip's joint angle (a ball joint's
  rotation error as a rotation vector), with gains ``w^2 M`` and ``2 z w M``, where ``M`` is
  the joint-space inertia the dof carries (the diagonal of the mass matrix: the bodies below
  the joint, as posed) and ``w = 2 pi servo_frequency``: every joint answers with the same
  natural frequency whatever it carries (a hip moves a leg, a wrist a hand);
- **pins**: a spring-damper force at each body's centre of mass toward where the clip puts it,
  and a torque toward its orientation (``w^2 m``, ``2 z w m`` for the body's mass, its mean
  principal moment for the torque), scaled by the body's **pin weight**; the pins keep the
  figure where the clip has it (its balance); without them (``pin_weight=0``) the servos keep
  the joints' angles but nothing holds the body up and it falls.

The clip's targets are what the ragdoll can reach: each body's orientation relative to its
parent body as the clip has it (joints between two bodies that carry none, such as CMU's
``lowerback``, keep their start rotation in the ragdoll: their motion is folded into the body
below), joint angles moved into their ranges, the root where the clip puts it, and the whole
motion raised by the median depth its lowest capsule reaches into the floor over the whole
clip (a figure whose
capsules make its feet thicker than the clip's would otherwise be pinned into the floor and
bend at the ankles; a hand that brushes the floor for a moment is left to the contacts); a
start pose still in the floor is lifted out of it, as the passive ragdoll's is (``lifted``
says by how much in all).

A :class:`Hit` is an impulse (N s) at a point of a body at a time ("an arrow in the left
forearm"): it is applied in one step, and the struck body's servo and pin strengths drop to
``hit_strength`` (their neighbours' less: by ``falloff`` per body away in the body tree), then
recover over ``recovery`` seconds (the weakness falls as ``1 - u^2``, ``u`` the share of
the time gone: slow at first), after which the body is back on the clip.
Several hits take the weakest strength.

The result is a clip from time 0 (the start, ``at`` of the source clip), keyed at ``fps``: the
root's translation and rotation and every body joint's local rotation, as simulated; joints
between bodies keep their start TRS (as in the simulation), joints below the bodies (fingers)
follow the source clip. The time step is as in :mod:`~armatura.physics.passive`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from armatura._checks import Float, positive
from armatura.anim.clip import Clip
from armatura.anim.record import record
from armatura.anim.sample import sample
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.physics import _mujoco
from armatura.physics._mujoco import Impulse, Push, Tracking
from armatura.physics.coords import (
    cap_velocities,
    clamp_coordinates,
    coordinate_velocities,
    from_coordinates,
    stop_at_limits,
    to_coordinates,
)
from armatura.physics.passive import _timestep, lowest_point
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.physics.rig import overlapping_pairs
from armatura.physics.settings import Prop, Settings
from armatura.skeleton import Pose, local_to_model

__all__ = [
    "ActiveResult",
    "Drive",
    "Hit",
    "active_ragdoll",
    "hit_strengths",
    "reachable_pose",
    "tracking_error",
]


@dataclass(frozen=True, slots=True)
class Hit:
    """An ``impulse`` (N s, model frame) on ``body`` at ``point`` (the body's frame, m) at
    ``time`` (s after the start)."""

    body: int
    point: tuple[float, float, float]
    impulse: tuple[float, float, float]
    time: float

    def __post_init__(self) -> None:
        for name in ("point", "impulse"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValidationError(f"Hit.{name}: expected 3 finite numbers, got {value}")
            object.__setattr__(self, name, tuple(float(x) for x in value))
        if not isinstance(self.time, int | float) or not (
            math.isfinite(self.time) and self.time >= 0
        ):
            raise ValidationError(f"Hit.time: expected a time >= 0 s, got {self.time!r}")
        if not isinstance(self.body, int | np.integer) or self.body < 0:
            raise ValidationError(f"Hit.body: expected a body index, got {self.body!r}")


@dataclass(frozen=True, slots=True)
class Drive:
    """The muscles of :func:`active_ragdoll`: ``servo_frequency`` and ``pin_frequency``
    (Hz, the natural frequency of a joint or a body about its target), their damping ratios,
    ``servo_weight`` and ``pin_weight`` (0 to 1, every body's; 0 switches them off), and a
    hit's ``hit_strength`` (what is left of the struck body's strengths, 0 to 1),
    ``recovery`` (s back to full strength) and ``falloff`` (the share of the drop a body one
    step further away in the body tree takes)."""

    servo_frequency: float = 10.0
    servo_damping: float = 1.0
    pin_frequency: float = 6.0
    pin_damping: float = 1.0
    servo_weight: float = 1.0
    pin_weight: float = 1.0
    hit_strength: float = 0.0
    recovery: float = 0.8
    falloff: float = 0.8

    def __post_init__(self) -> None:
        for name in (
            "servo_frequency", "servo_damping", "pin_frequency", "pin_damping", "servo_weight",
            "pin_weight", "hit_strength", "recovery", "falloff",
        ):  # fmt: skip
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValidationError(f"Drive.{name}: expected a number >= 0, got {value!r}")
        for name in ("servo_weight", "pin_weight", "hit_strength", "falloff"):
            if getattr(self, name) > 1:
                raise ValidationError(f"Drive.{name}: expected 0 to 1, got {getattr(self, name)}")
        if self.servo_frequency * 2 * math.pi * 1e-3 > 1 or self.pin_frequency * 2e-3 * math.pi > 1:
            raise ValidationError("Drive: expected frequencies under 160 Hz")


@dataclass(frozen=True, slots=True)
class ActiveResult:
    """``clip`` (keyed at ``times``, from 0), the ``target`` clip it tracked (the source from
    ``at``, as the ragdoll can reach it, same keys), each body's muscle ``strength (T, B)``
    (1: full, less after a hit), the ``kinetic`` energy (J) and ``lowest`` capsule point (m)
    at each key, the ``timestep`` (s), how far the motion was ``lifted`` (m), and how many
    joints were ``clamped`` and velocities ``capped`` at the start."""

    clip: Clip
    target: Clip
    times: Float
    strength: Float
    kinetic: Float
    lowest: Float
    timestep: float
    lifted: float
    clamped: int
    capped: int


def _tree_distance(spec: RagdollSpec) -> np.ndarray:
    """Steps ``(B, B)`` from a struck body (row) to every body in the body tree, 0 for the
    struck body and the bodies below it (what hangs on a forearm falls with it)."""
    count = spec.body_count
    far = np.full((count, count), count, dtype=np.int64)
    np.fill_diagonal(far, 0)
    for b in range(1, count):
        p = int(spec.body_parent[b])
        far[b, p] = far[p, b] = 1
    for k in range(count):  # Floyd-Warshall over bodies (a few dozen)
        far = np.minimum(far, far[:, k : k + 1] + far[k : k + 1, :])
    for b in range(1, count):  # below: parents come first, so one pass down the tree
        far[:, b] = np.where(far[:, int(spec.body_parent[b])] == 0, 0, far[:, b])
        far[b, b] = 0
    return far


def hit_strengths(
    spec: RagdollSpec, hits: Sequence[Hit], times: Float, drive: Drive | None = None
) -> Float:
    """Each body's muscle strength ``(T, B)`` at ``times`` (s after the start) under ``hits``
    (module doc): 1 before a hit, ``hit_strength`` on the struck body right after it (a body
    ``d`` steps away: ``1 - (1 - hit_strength) falloff^d``), back to 1 over ``recovery``
    seconds (weakness ``1 - u^2``)."""
    drive = drive or Drive()
    t: Float = np.asarray(times, dtype=np.float64)
    out = np.ones((*t.shape, spec.body_count))
    if not hits:
        return out
    far = _tree_distance(spec)
    for hit in hits:
        drop = (1.0 - drive.hit_strength) * drive.falloff ** far[hit.body].astype(np.float64)
        if drive.recovery > 0:
            u = np.clip((t - hit.time) / drive.recovery, 0.0, 1.0)
            left = 1.0 - u * u
        else:
            left = np.zeros_like(t)
        left = np.where(t >= hit.time, left, 0.0)
        out = np.minimum(out, 1.0 - left[..., None] * drop)
    return out


def reachable_pose(spec: RagdollSpec, start: Pose, poses: Pose) -> Pose:
    """``poses (..., J, .)`` as the ragdoll built on ``start`` can take them (module doc):
    each body's rotation relative to its parent body's as ``poses`` have it, folded into the
    body's joint (the joints between keep ``start``'s TRS), the root placed as in ``poses``;
    joints below the bodies as in ``poses``. Joint ranges are not applied here."""
    skeleton = spec.skeleton
    model = local_to_model(skeleton, poses)
    rest_model = local_to_model(skeleton, start)
    rotation = poses.rotation.copy()
    translation = poses.translation.copy()
    scale = poses.scale.copy()
    below = np.zeros(len(skeleton), dtype=bool)  # carries a body further down the tree
    body_joints = set(int(j) for j in spec.body_joint)
    for j in range(len(skeleton) - 1, -1, -1):
        p = int(skeleton.parents[j])
        if p >= 0 and (below[j] or j in body_joints):
            below[p] = True
    for j in skeleton.subtree(spec.root_joint):
        if j not in body_joints and below[j]:
            rotation[..., j, :] = start.rotation[j]
            translation[..., j, :] = start.translation[j]
            scale[..., j, :] = start.scale[j]
    for b in range(1, spec.body_count):
        j = int(spec.body_joint[b])
        above = int(spec.body_joint[spec.body_parent[b]])
        parent = int(skeleton.parents[j])
        relative = np.swapaxes(model[..., above, :3, :3], -1, -2) @ model[..., j, :3, :3]
        chain = rest_model[above, :3, :3].T @ rest_model[parent, :3, :3]
        local = chain.T @ relative
        local = local / np.linalg.norm(local, axis=-2, keepdims=True)  # strip joint scale
        rotation[..., j, :] = quat.from_matrix(local)
    return Pose(translation, rotation, scale)


def _floor_lift(spec: RagdollSpec, clip: Clip, start: Pose) -> float:
    """How far to raise ``clip`` (m): the median depth of its lowest capsule under the floor
    over the whole clip (at 30 frames a second, as the ragdoll built on ``start`` takes it)."""
    if spec.joint_type[0] != "free":
        return 0.0
    count = max(2, round((clip.end - clip.start) * 30.0) + 1)
    poses = sample(clip, spec.skeleton, np.linspace(clip.start, clip.end, count))
    q, _ = clamp_coordinates(spec, to_coordinates(spec, reachable_pose(spec, start, poses)))
    return max(0.0, -float(np.median(lowest_point(spec, from_coordinates(spec, start, q)))))


def _body_targets(spec: RagdollSpec, pose: Pose) -> tuple[Float, Float]:
    """Centres of mass ``(..., B, 3)`` and rotations ``(..., B, 3, 3)`` of the bodies."""
    frames = local_to_model(spec.skeleton, pose)[..., spec.body_joint, :, :]
    rot = frames[..., :3, :3] / np.linalg.norm(frames[..., :3, :3], axis=-2, keepdims=True)
    com = np.einsum("...bij,bj->...bi", frames[..., :3, :3], spec.com) + frames[..., :3, 3]
    return com, rot


def _spin(rot: Float, dt: float) -> Float:
    """World angular velocities ``(S, B, 3)`` from rotations ``(S + 2, B, 3, 3)`` (central)."""
    turn = np.einsum("...ij,...kj->...ik", rot[2:], rot[:-2])
    return quat.as_rotvec(quat.from_matrix(turn)) / (2.0 * dt)


def active_ragdoll(
    spec: RagdollSpec,
    clip: Clip,
    at: float | None = None,
    *,
    duration: float | None = None,
    fps: float = 60.0,
    drive: Drive | None = None,
    hits: Sequence[Hit] = (),
    pushes: Sequence[Push] = (),
    settings: Settings | None = None,
    props: Sequence[Prop] = (),
    name: str | None = None,
) -> ActiveResult:
    """Drive the ragdoll along ``clip`` from ``at`` (its start if None) for ``duration``
    seconds (to the clip's end if None) and bake it at ``fps`` (module doc)."""
    at = clip.start if at is None else at
    duration = clip.end - at if duration is None else duration
    for label, value in (("at", at), ("duration", duration), ("fps", fps)):
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValidationError(f"{label}: expected a finite number, got {value!r}")
    duration, fps = positive(duration, "duration"), positive(fps, "fps")
    if not clip.start - 1e-3 <= at <= clip.end + 1e-3:
        raise ValidationError(
            f"at: expected a time within the clip, {clip.start:g} to {clip.end:g} s, got {at:g}"
        )
    at = min(max(float(at), clip.start), clip.end)
    drive = drive or Drive()
    for hit in hits:
        if hit.body >= spec.body_count:
            raise ValidationError(
                f"Hit.body: expected a body index below {spec.body_count}, got {hit.body}"
            )
        if hit.time > duration:
            raise ValidationError(
                f"hit: expected a time within the {duration:g} s simulated, got {hit.time:g} s"
            )
    settings = settings or Settings()
    dt, every = _timestep(fps, settings.timestep)
    settings = dataclasses.replace(settings, timestep=dt)
    skeleton = spec.skeleton
    frames = max(1, round(duration * fps))
    steps = frames * every
    # the clip at every step, one step either side (held at its ends)
    times = at + dt * np.arange(-1, steps + 2)
    start = sample(clip, skeleton, np.array([at]))[0]
    wanted = reachable_pose(
        spec, start, sample(clip, skeleton, np.clip(times, clip.start, clip.end))
    )
    q_all, _ = clamp_coordinates(spec, to_coordinates(spec, wanted))
    lifted = _floor_lift(spec, clip, start)
    q_all[:, 1] += lifted
    target = from_coordinates(spec, start, q_all)
    keep_below = ~np.isin(np.arange(len(skeleton)), spec.body_joint)  # fingers: the clip's
    target = Pose(
        np.where(keep_below[:, None], wanted.translation, target.translation),
        np.where(keep_below[:, None], wanted.rotation, target.rotation),
        wanted.scale,
    )
    com, rot = _body_targets(spec, target)
    v_all = coordinate_velocities(spec, q_all[:-2], q_all[2:], 2.0 * dt)
    # the start state: the clip's pose and velocity at ``at``, as the passive ragdoll takes it
    coordinates = q_all[1].copy()
    velocities, capped = cap_velocities(spec, v_all[0])
    velocities = stop_at_limits(spec, coordinates, velocities)
    _, clamped = clamp_coordinates(spec, to_coordinates(spec, wanted[1]))
    if spec.joint_type[0] == "free":  # and the start out of the floor
        low = float(lowest_point(spec, from_coordinates(spec, start, coordinates)))
        if low < 0.0:
            lifted -= low
            coordinates[1] -= low
    placed = from_coordinates(spec, start, coordinates)
    touching = sorted(
        overlapping_pairs(local_to_model(skeleton, placed)[spec.body_joint], spec.capsule,
                          spec.radius)
    )  # fmt: skip
    step_times = dt * np.arange(1, steps + 1, dtype=np.float64)  # each step's end
    strength = hit_strengths(spec, hits, step_times, drive)
    tracking = Tracking(
        coordinates=q_all[2:-1], velocities=v_all[1:],
        position=com[2:-1], velocity=(com[3:] - com[1:-2]) / (2.0 * dt),
        rotation=rot[2:-1], angular=_spin(rot[1:], dt),
        servo=drive.servo_weight * strength, pin=drive.pin_weight * strength,
        servo_frequency=2 * math.pi * drive.servo_frequency, servo_damping=drive.servo_damping,
        pin_frequency=2 * math.pi * drive.pin_frequency, pin_damping=drive.pin_damping,
    )  # fmt: skip
    impulses = [
        Impulse(h.body, h.point, h.impulse, min(steps - 1, round(h.time / dt))) for h in hits
    ]
    rec = _mujoco.simulate_active(
        spec, start, coordinates, velocities, tracking, every=every, settings=settings,
        props=props, pushes=pushes, impulses=impulses, exclude=touching,
    )  # fmt: skip
    if not np.all(np.isfinite(rec.coordinates)):
        raise ValidationError("ragdoll: the simulation diverged (NaN); try a smaller timestep")
    keys = np.arange(frames + 1) / fps
    rows = np.arange(frames + 1) * every + 1  # row k of the targets is time k * dt - dt
    key_target = target[rows]
    baked = from_coordinates(spec, start, rec.coordinates)
    baked = Pose(
        np.where(keep_below[:, None], key_target.translation, baked.translation),
        np.where(keep_below[:, None], key_target.rotation, baked.rotation),
        key_target.scale,
    )
    label = name or f"{clip.name} active ragdoll"
    out = record(label, skeleton, keys, baked)
    tracked = record(f"{clip.name} target", skeleton, keys, key_target)
    key_strength = np.concatenate([np.ones((1, spec.body_count)), strength[every - 1 :: every]])
    return ActiveResult(
        out, tracked, keys, key_strength, rec.kinetic, rec.lowest, dt, lifted, clamped, capped
    )


def tracking_error(spec: RagdollSpec, result: ActiveResult) -> tuple[Float, Float]:
    """How far ``result.clip`` is from ``result.target`` at each key: the mean joint-angle
    error ``(T,)`` (rad; every hinge's angle, every ball's rotation angle, each joint dof
    counting once) and the root's distance ``(T,)`` (m)."""
    skeleton = spec.skeleton
    got = sample(result.clip, skeleton, result.times)
    want = sample(result.target, skeleton, result.times)
    q, p = to_coordinates(spec, got), to_coordinates(spec, want)
    errors: list[Float] = []
    at = 0
    for b, kind in enumerate(spec.joint_type):
        n = {"free": 7, "fixed": 0, "ball": 4, "hinges": spec.hinges_of(b).size}[kind]
        if kind == "ball":
            errors.append(quat.angle_between(q[..., at : at + 4], p[..., at : at + 4])[..., None])
        elif kind == "hinges":
            step = q[..., at : at + n] - p[..., at : at + n]
            errors.append(np.abs((step + np.pi) % (2 * np.pi) - np.pi))
        at += n
    angle = np.concatenate(errors, axis=-1).mean(axis=-1) if errors else np.zeros(len(q))
    root = spec.root_joint
    where = local_to_model(skeleton, got)[..., root, :3, 3]
    there = local_to_model(skeleton, want)[..., root, :3, 3]
    return angle, np.linalg.norm(where - there, axis=-1)
