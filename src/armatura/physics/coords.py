"""Poses as a ragdoll's generalized coordinates and back: the simulator's state vector.

The layout is MuJoCo's ``qpos`` order, with quaternions x, y, z, w (the adapter swaps them):
for a ``free`` root its model-space position (3) and rotation (4); then, body by body, a
``ball`` joint's delta rotation (4) or a ``hinges`` joint's angles (1 to 3). Velocities
(``qvel`` order): the root's linear velocity (model frame) and angular velocity (its own
frame), a ball's angular velocity (its own frame), the hinges' rates.

Hinge angles are the intrinsic angles of the delta from rest about the body's hinge axes, in
order: with the axes as the columns of ``B`` (orthonormal, right-handed, a third made as
``a_1 x a_2`` for two hinges), ``B^T delta B = R_x(q_1) R_y(q_2) R_z(q_3)``. Two hinges drop
the third angle (a twist the joint cannot make); one hinge takes the delta's twist about it.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float
from armatura.math import quat
from armatura.physics.ragdoll_spec import RagdollSpec
from armatura.skeleton import Pose, local_to_model

__all__ = [
    "MAX_ANGULAR_SPEED",
    "MAX_SPEED",
    "cap_velocities",
    "clamp_coordinates",
    "coordinate_count",
    "coordinate_velocities",
    "from_coordinates",
    "quaternion_starts",
    "stop_at_limits",
    "to_coordinates",
]


def _slices(spec: RagdollSpec) -> list[tuple[int, int, int]]:
    """Per body ``(start, stop)`` in the coordinates and in the velocities."""
    out, q, v = [], 0, 0
    for b, kind in enumerate(spec.joint_type):
        n = spec.hinges_of(b).size
        dq, dv = {"free": (7, 6), "fixed": (0, 0), "ball": (4, 3), "hinges": (n, n)}[kind]
        out.append((q, q + dq, v))
        q, v = q + dq, v + dv
    return out


def coordinate_count(spec: RagdollSpec) -> tuple[int, int]:
    """Lengths of the coordinates and of the velocities."""
    q = v = 0
    for b, kind in enumerate(spec.joint_type):
        n = spec.hinges_of(b).size
        dq, dv = {"free": (7, 6), "fixed": (0, 0), "ball": (4, 3), "hinges": (n, n)}[kind]
        q, v = q + dq, v + dv
    return q, v


def quaternion_starts(spec: RagdollSpec) -> list[int]:
    """Where each quaternion (x, y, z, w) starts in the coordinates: a free root's rotation and
    every ball joint's (for the adapter, which swaps them to w, x, y, z)."""
    out = []
    for (start, _, _), kind in zip(_slices(spec), spec.joint_type, strict=True):
        if kind == "free":
            out.append(start + 3)
        elif kind == "ball":
            out.append(start)
    return out


#: Fastest joint rotation a start state keeps (rad/s; a pitcher's elbow reaches about 40).
MAX_ANGULAR_SPEED = 20.0
#: Fastest root translation a start state keeps (m/s; a sprinter reaches about 12).
MAX_SPEED = 15.0


def cap_velocities(spec: RagdollSpec, velocities: Float) -> tuple[Float, int]:
    """``velocities`` with every joint's angular velocity (a ball's vector, a body's hinge
    rates together) at most :data:`MAX_ANGULAR_SPEED` and the root's at most :data:`MAX_SPEED`
    (m/s) and :data:`MAX_ANGULAR_SPEED`, scaled down keeping their direction; and how many were
    slowed."""
    v = np.array(velocities, dtype=np.float64)
    blocks: list[tuple[int, int, float]] = []
    for b, ((_, _, a), kind) in enumerate(zip(_slices(spec), spec.joint_type, strict=True)):
        n = {"free": 0, "fixed": 0, "ball": 3, "hinges": spec.hinges_of(b).size}[kind]
        if kind == "free":
            blocks += [(a, a + 3, MAX_SPEED), (a + 3, a + 6, MAX_ANGULAR_SPEED)]
        elif n:
            blocks.append((a, a + n, MAX_ANGULAR_SPEED))
    capped = 0
    for a, z, limit in blocks:
        speed = np.linalg.norm(v[..., a:z], axis=-1, keepdims=True)
        over = speed > limit
        capped += int(np.count_nonzero(over))
        v[..., a:z] *= np.where(over, limit / np.maximum(speed, 1e-300), 1.0)
    return v, capped


def _basis(axes: Float) -> Float:
    """``(3, 3)`` columns: the hinge axes, completed to a right-handed frame."""
    if len(axes) == 1:
        return axes.T
    third = axes[2] if len(axes) == 3 else np.cross(axes[0], axes[1])
    return np.stack([axes[0], axes[1], third], axis=-1)


def _angles(delta: Float, axes: Float) -> Float:
    """Hinge angles ``(..., k)`` of ``delta (..., 4)`` (module doc)."""
    if len(axes) == 1:
        along = np.einsum("...i,i->...", delta[..., :3], axes[0])
        angle = 2.0 * np.arctan2(along, delta[..., 3])
        return ((angle + np.pi) % (2 * np.pi) - np.pi)[..., None]
    b = _basis(axes)
    m = np.einsum("ji,...jk,kl->...il", b, quat.as_matrix(delta), b)
    first = np.arctan2(-m[..., 1, 2], m[..., 2, 2])
    second = np.arcsin(np.clip(m[..., 0, 2], -1.0, 1.0))
    third = np.arctan2(-m[..., 0, 1], m[..., 0, 0])
    return np.stack([first, second, third][: len(axes)], axis=-1)


def _compose(angles: Float, axes: Float) -> Float:
    out = quat.identity(angles.shape[:-1])
    for k in range(len(axes)):
        out = quat.multiply(out, quat.from_axis_angle(axes[k], angles[..., k]))
    return out


def _root_world(spec: RagdollSpec, pose: Pose) -> Float:
    return local_to_model(spec.skeleton, pose)[..., spec.root_joint, :, :]


def to_coordinates(spec: RagdollSpec, pose: Pose) -> Float:
    """The coordinates ``(..., nq)`` of ``pose (..., J, .)`` (module doc)."""
    rest = spec.skeleton.rest.rotation
    shape = pose.shape
    parts: list[Float] = []
    for b, kind in enumerate(spec.joint_type):
        j = int(spec.body_joint[b])
        if kind == "free":
            world = _root_world(spec, pose)
            parts += [world[..., :3, 3], quat.from_matrix(world[..., :3, :3])]
        elif kind in ("ball", "hinges"):
            delta = quat.multiply(quat.conjugate(rest[j]), pose.rotation[..., j, :])
            if kind == "ball":
                parts.append(quat.canonical(delta))
            else:
                parts.append(_angles(delta, spec.hinge_axis[spec.hinges_of(b)]))
    return np.concatenate(parts, axis=-1) if parts else np.zeros((*shape, 0))


def from_coordinates(spec: RagdollSpec, start: Pose, coordinates: Float) -> Pose:
    """The pose of ``coordinates (..., nq)``: ``start`` (one pose, ``(J, .)``) with the body
    joints turned and the root placed as they say (every other joint keeps its start TRS)."""
    q = np.asarray(coordinates, dtype=np.float64)
    shape = q.shape[:-1]
    rest = spec.skeleton.rest.rotation
    full = start.broadcast_to(shape)
    rotation, translation = full.rotation.copy(), full.translation.copy()
    root = spec.root_joint
    for b, ((a, z, _), kind) in enumerate(zip(_slices(spec), spec.joint_type, strict=True)):
        j = int(spec.body_joint[b])
        if kind == "free":
            world_q = quat.normalize(q[..., a + 3 : a + 7])
            p = int(spec.skeleton.parents[root])
            if p < 0:
                translation[..., root, :] = q[..., a : a + 3]
                rotation[..., root, :] = world_q
            else:
                parent = local_to_model(spec.skeleton, start)[p]
                inv = np.linalg.inv(parent)
                translation[..., root, :] = q[..., a : a + 3] @ inv[:3, :3].T + inv[:3, 3]
                rotation[..., root, :] = quat.multiply(
                    quat.from_matrix(inv[:3, :3] / np.linalg.norm(inv[:3, :3], axis=0)), world_q
                )
        elif kind == "ball":
            rotation[..., j, :] = quat.multiply(rest[j], quat.normalize(q[..., a:z]))
        elif kind == "hinges":
            delta = _compose(q[..., a:z], spec.hinge_axis[spec.hinges_of(b)])
            rotation[..., j, :] = quat.multiply(rest[j], delta)
    return Pose(translation, rotation, full.scale)


def clamp_coordinates(spec: RagdollSpec, coordinates: Float) -> tuple[Float, int]:
    """``coordinates`` with every hinge and ball inside its range, and how many were moved."""
    q = np.array(coordinates, dtype=np.float64)
    moved = 0
    for b, ((a, z, _), kind) in enumerate(zip(_slices(spec), spec.joint_type, strict=True)):
        if kind == "hinges":
            lo, hi = spec.hinge_range[spec.hinges_of(b)].T
            clipped = np.clip(q[..., a:z], lo, hi)
            moved += int(np.count_nonzero(np.any(np.abs(clipped - q[..., a:z]) > 1e-12, axis=-1)))
            q[..., a:z] = clipped
        elif kind == "ball":
            axis, angle = quat.as_axis_angle(q[..., a:z])
            limit = float(spec.ball_range[b])
            over = angle > limit
            moved += int(np.count_nonzero(over))
            q[..., a:z] = np.where(
                over[..., None], quat.from_axis_angle(axis, np.minimum(angle, limit)), q[..., a:z]
            )
    return q, moved


def stop_at_limits(spec: RagdollSpec, coordinates: Float, velocities: Float) -> Float:
    """``velocities`` without the motion that would take a joint sitting on a limit of its
    range (as :func:`clamp_coordinates` leaves it) further out: a hinge's outward rate, a
    ball's whole angular velocity."""
    v = np.array(velocities, dtype=np.float64)
    q = np.asarray(coordinates, dtype=np.float64)
    for b, ((a, z, w), kind) in enumerate(zip(_slices(spec), spec.joint_type, strict=True)):
        if kind == "hinges":
            lo, hi = spec.hinge_range[spec.hinges_of(b)].T
            n = z - a
            rate = v[..., w : w + n]
            out = ((q[..., a:z] <= lo + 1e-9) & (rate < 0)) | (
                (q[..., a:z] >= hi - 1e-9) & (rate > 0)
            )
            v[..., w : w + n] = np.where(out, 0.0, rate)
        elif kind == "ball":
            _, angle = quat.as_axis_angle(q[..., a:z])
            at_limit = angle >= spec.ball_range[b] - 1e-9
            v[..., w : w + 3] = np.where(at_limit[..., None], 0.0, v[..., w : w + 3])
    return v


def _rotation_rate(q0: Float, q1: Float, h: float) -> Float:
    return quat.as_rotvec(quat.multiply(quat.conjugate(q0), q1)) / h


def coordinate_velocities(spec: RagdollSpec, before: Float, after: Float, h: float) -> Float:
    """Velocities ``(..., nv)`` that take ``before`` to ``after`` in ``h`` seconds (a finite
    difference: per-joint angular rates in each joint's own frame, hinge rates wrapped)."""
    parts: list[Float] = []
    for (a, z, _), kind in zip(_slices(spec), spec.joint_type, strict=True):
        if kind == "free":
            parts.append((after[..., a : a + 3] - before[..., a : a + 3]) / h)
            parts.append(_rotation_rate(before[..., a + 3 : z], after[..., a + 3 : z], h))
        elif kind == "ball":
            parts.append(_rotation_rate(before[..., a:z], after[..., a:z], h))
        elif kind == "hinges":
            step = after[..., a:z] - before[..., a:z]
            parts.append(((step + np.pi) % (2 * np.pi) - np.pi) / h)
    shape = np.shape(before)[:-1]
    return np.concatenate(parts, axis=-1) if parts else np.zeros((*shape, 0))
