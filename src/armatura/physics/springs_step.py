"""The spring-bone update (VRM's Verlet step), frame by frame, vectorized over chains.

:func:`start` and :func:`step` are the live form (``state = step(state, rig, pose, time)``,
one animated pose per call); :func:`simulate` runs them over a sampled clip (forward
kinematics of the animation in one call for every frame); :func:`bake_springs` samples a clip,
simulates and returns the clip with the heads' rotations keyed at every time. All heads at one
depth of the skeleton move in one set of array operations, whatever chain they belong to; the
Python loops run over depths (parents first) and frames, which are sequential here.

Per head, from the tail of the last two frames (``current``, ``previous``; kept in the chain's
center space and carried into the model by the center's matrix of this frame)::

    next = current + (current - previous) * (1 - drag)
           + dt * (stiffness * animated_direction + gravity_power * gravity_dir)
    next = head + length * normalize(next - head)

then :func:`~armatura.physics.springs_collide.sweep` carries the tail from where it was toward
``next`` against the colliders' motion over the frame, and the head turns by the shortest arc
that points its bone at the tail. The animated direction and length are the input
animation's (the rest pose where the clip leaves the joint alone): the spring pulls toward the
animation, as VRM pulls toward the rest rotation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.anim.clip import Channel, Clip
from armatura.anim.sample import sample
from armatura.anim.track import Track
from armatura.errors import ValidationError
from armatura.math import transform
from armatura.physics.springs import SpringRig, collider_ends_model
from armatura.physics.springs_collide import push_out, sweep
from armatura.skeleton.fk import local_to_model
from armatura.skeleton.pose import Pose

__all__ = ["SpringResult", "SpringState", "bake_springs", "simulate", "start", "step"]

Bool = NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class SpringState:
    """The simulation after one frame at ``time``: tails ``current`` and ``previous`` (center
    space, ``(L, 3)``), the model-space ``tail`` and ``head`` and collider ``ends (K, 2, 3)``
    of this frame (where the next sweep starts), the heads' local ``rotation (L, 4)``,
    which tails are ``inside`` a collider (a bone within one) and the sub-steps used."""

    time: float
    current: Float
    previous: Float
    tail: Float
    head: Float
    ends: Float
    rotation: Float
    inside: Bool
    substeps: int


@dataclass(frozen=True, slots=True)
class SpringResult:
    """Every frame of a simulation: ``rotation (T, L, 4)`` (local, of ``rig.head``), model
    ``tail (T, L, 3)``, ``inside (T, L)`` and ``substeps (T,)`` (the most of any depth)."""

    times: Float
    rotation: Float
    tail: Float
    inside: Bool
    substeps: NDArray[np.int64]


def _unit(v: Float, fallback: Float) -> Float:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(n > 1e-300, v / np.where(n > 1e-300, n, 1.0), fallback)


# lean forms of armatura.math for the inner loop (inputs already checked, shapes (n, .))
def _cross(a: Float, b: Float) -> Float:
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _rotate(q: Float, v: Float) -> Float:
    """``q`` (unit, x y z w) applied to ``v``."""
    u, w = q[:, :3], q[:, 3:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def _multiply(a: Float, b: Float) -> Float:
    """Hamilton product ``a b`` (``b`` first)."""
    au, aw, bu, bw = a[:, :3], a[:, 3:], b[:, :3], b[:, 3:]
    xyz = aw * bu + bw * au + _cross(au, bu)
    w = aw * bw - np.sum(au * bu, axis=-1, keepdims=True)
    return np.concatenate([xyz, w], axis=-1)


def _arc(u: Float, v: Float) -> Float:
    """The shortest-arc rotation taking direction ``u`` to ``v`` (non-zero), normalized; a
    half turn about a perpendicular axis when they are opposite."""
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    q = np.concatenate([_cross(u, v), 1.0 + np.sum(u * v, axis=-1, keepdims=True)], axis=-1)
    opposite = q[:, 3] < 1e-12
    if opposite.any():
        other = np.where(np.abs(u[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
        axis = _cross(u, other)
        q[opposite] = np.concatenate([axis, np.zeros((axis.shape[0], 1))], axis=-1)[opposite]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _basis(q: Float, scale: Float) -> Float:
    """Rotation matrices of ``q`` times ``scale`` per column, ``(n, 3, 3)``."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    m = np.empty((q.shape[0], 3, 3))
    m[:, 0, 0] = 1 - 2 * (y * y + z * z)
    m[:, 0, 1] = 2 * (x * y - w * z)
    m[:, 0, 2] = 2 * (x * z + w * y)
    m[:, 1, 0] = 2 * (x * y + w * z)
    m[:, 1, 1] = 1 - 2 * (x * x + z * z)
    m[:, 1, 2] = 2 * (y * z - w * x)
    m[:, 2, 0] = 2 * (x * z - w * y)
    m[:, 2, 1] = 2 * (y * z + w * x)
    m[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return m * scale[:, None, :]


def _child(frame: Float, translation: Float, rotation: Float, scale: Float) -> Float:
    """``frame @ T R S`` for model matrices ``frame (n, 4, 4)``."""
    out = np.empty_like(frame)
    out[:, :3, :3] = frame[:, :3, :3] @ _basis(rotation, scale)
    out[:, :3, 3] = np.einsum("nij,nj->ni", frame[:, :3, :3], translation) + frame[:, :3, 3]
    out[:, 3] = frame[:, 3]
    return out


def _centres(rig: SpringRig, model: Float) -> tuple[Float, Float] | None:
    """Each link's center matrix from model matrices ``(..., J, 4, 4)``, and its inverse
    (None when no chain has a center)."""
    if not np.any(rig.center >= 0):
        return None
    eye = np.broadcast_to(np.eye(4), (*model.shape[:-3], rig.center.size, 4, 4))
    picked = model[..., np.maximum(rig.center, 0), :, :]
    centre = np.where((rig.center >= 0)[:, None, None], picked, eye)
    return centre, transform.inverse(centre)


def _frame(
    rig: SpringRig,
    pose: tuple[Float, Float, Float],
    model: Float,
    time: float,
    state: SpringState | None,
    ends: Float,
    centres: tuple[Float, Float] | None,
) -> SpringState:
    """One frame: local translation, rotation and scale ``(J, .)``, their model matrices
    ``(J, 4, 4)``, the colliders' ``ends (K, 2, 3)`` and the links' center matrices and their
    inverses."""
    parents = rig.skeleton.parents
    t, r, s = pose
    world = model.copy()
    reach = rig.collider_radius[None, :] + rig.hit_radius[:, None]  # (L, K)
    links = rig.head.size
    tail, head = np.empty((links, 3)), np.empty((links, 3))
    rotation, inside = np.empty((links, 4)), np.zeros(links, dtype=bool)
    substeps = 1
    dt = 0.0 if state is None else time - state.time
    for level, lead in zip(rig.levels, rig.between, strict=True):
        if lead.size:
            world[lead] = _child(world[parents[lead]], t[lead], r[lead], s[lead])
        if level.size == 0:
            continue
        h, c = rig.head[level], rig.tail[level]
        frame = world[parents[h]]
        linear = frame[:, :3, :3]
        bone = s[h] * t[c]  # the tail in the head's frame before its rotation
        aim = np.einsum("nij,nj->ni", linear, _rotate(r[h], bone))
        length = np.linalg.norm(aim, axis=-1)
        direction = aim / length[:, None]
        here = np.einsum("nij,nj->ni", linear, t[h]) + frame[:, :3, 3]
        if state is None:
            goal, stuck = push_out(here + aim, here, length, ends, reach[level], rig.mask[level])
        else:
            current, previous = state.current[level], state.previous[level]
            if centres is not None:
                current = transform.transform_points(centres[0][level], current)
                previous = transform.transform_points(centres[0][level], previous)
            goal = (
                current
                + (current - previous) * (1.0 - rig.drag[level, None])
                + dt * (rig.stiffness[level, None] * direction + rig.gravity[level])
            )
            goal = here + length[:, None] * _unit(goal - here, direction)
            goal, stuck, count = sweep(
                state.tail[level], state.head[level], here, goal, state.ends, ends,
                reach[level], rig.mask[level],
            )  # fmt: skip
            substeps = max(substeps, count)
        towards = np.linalg.solve(linear, (goal - here)[..., None])[..., 0]
        inverse = r[h] * [-1.0, -1.0, -1.0, 1.0]
        turned = _multiply(r[h], _arc(bone, _rotate(inverse, towards)))
        rotation[level] = turned / np.linalg.norm(turned, axis=-1, keepdims=True)
        world[h] = _child(frame, t[h], rotation[level], s[h])
        tail[level], head[level], inside[level] = goal, here, stuck
    current = tail if centres is None else transform.transform_points(centres[1], tail)
    previous = current if state is None else state.current
    return SpringState(time, current, previous, tail, head, ends, rotation, inside, substeps)


def _arrays(pose: Pose) -> tuple[Float, Float, Float]:
    return pose.translation, pose.rotation, pose.scale


def _one(rig: SpringRig, pose: Pose) -> Pose:
    if not isinstance(pose, Pose) or pose.shape != () or pose.joint_count != len(rig.skeleton):
        raise ValidationError(
            f"pose: expected one Pose of the rig's {len(rig.skeleton)} joints with no batch axes"
        )
    return pose


def start(rig: SpringRig, pose: Pose, time: float = 0.0) -> SpringState:
    """The state at ``time``: tails where the animated ``pose`` (``(J, .)``) puts them, pushed
    out of the colliders, at rest."""
    pose = _one(rig, pose)
    model = local_to_model(rig.skeleton, pose)
    ends, centres = collider_ends_model(rig, model), _centres(rig, model)
    return _frame(rig, _arrays(pose), model, float(time), None, ends, centres)


def step(state: SpringState, rig: SpringRig, pose: Pose, time: float) -> SpringState:
    """The state at ``time`` (after ``state.time``) for the animated ``pose`` (``(J, .)``)."""
    pose = _one(rig, pose)
    if not (np.isfinite(time) and time > state.time):
        raise ValidationError(f"time: expected a time after {state.time}, got {time}")
    model = local_to_model(rig.skeleton, pose)
    ends, centres = collider_ends_model(rig, model), _centres(rig, model)
    return _frame(rig, _arrays(pose), model, float(time), state, ends, centres)


def _times(times: ArrayLike) -> Float:
    t = as_float(times, "times").reshape(-1)
    if t.size < 1 or not np.all(np.isfinite(t)):
        raise ValidationError(f"times: expected finite times, got {t.size} values")
    if np.any(np.diff(t) <= 0.0):
        raise ValidationError("times: expected strictly increasing times")
    return t


def simulate(rig: SpringRig, pose: Pose, times: ArrayLike) -> SpringResult:
    """The springs over animated poses ``(T, J, .)`` at ``times (T,)`` (strictly increasing);
    the same numbers as :func:`start` and :func:`step` frame by frame."""
    t = _times(times)
    if not isinstance(pose, Pose) or pose.shape != (t.size,):
        raise ValidationError(f"pose: expected a Pose of shape ({t.size}, J) (one per time)")
    model = local_to_model(rig.skeleton, pose)
    ends, centres = collider_ends_model(rig, model), _centres(rig, model)

    def at(k: int) -> tuple[Float, tuple[Float, Float] | None]:
        return ends[k], None if centres is None else (centres[0][k], centres[1][k])

    local = _arrays(pose)
    state = _frame(rig, tuple(a[0] for a in local), model[0], float(t[0]), None, *at(0))
    states = [state]
    for k in range(1, t.size):
        frame = (local[0][k], local[1][k], local[2][k])
        state = _frame(rig, frame, model[k], float(t[k]), state, *at(k))
        states.append(state)
    return SpringResult(
        t,
        np.stack([s.rotation for s in states]),
        np.stack([s.tail for s in states]),
        np.stack([s.inside for s in states]),
        np.array([s.substeps for s in states], dtype=np.int64),
    )


def bake_springs(
    rig: SpringRig, clip: Clip, times: ArrayLike, *, name: str | None = None
) -> tuple[Clip, SpringResult]:
    """``clip`` sampled at ``times`` (at least two) and simulated; returns the clip with every
    head's rotation channel replaced by the simulated rotations keyed at ``times`` (linear),
    the other channels unchanged, and the :class:`SpringResult`."""
    t = _times(times)
    if t.size < 2:
        raise ValidationError(f"times: expected at least two times to key, got {t.size}")
    result = simulate(rig, sample(clip, rig.skeleton, t), t)
    heads = set(rig.link_names)
    kept = [c for c in clip.channels if not (c.path == "rotation" and c.target in heads)]
    baked = [
        Channel(joint, "rotation", Track(t, result.rotation[:, i]))
        for i, joint in enumerate(rig.link_names)
    ]
    return Clip(clip.name if name is None else name, (*kept, *baked)), result
