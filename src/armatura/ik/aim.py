"""Look-at IK for heads and eyes: a joint's forward axis aims at a target, shared along a chain.

See ``docs/ik.md`` ("Aim"). ``joints`` run from the root side to the aiming joint (e.g. spine,
neck, head), each a descendant of the one before. Joint ``i`` applies the fraction
``weights[i] / sum(weights[i:])`` of the rotation still needed, so the last joint (fraction 1)
finishes the aim exactly unless a limit stops it.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_vec3, broadcast
from armatura.errors import ValidationError
from armatura.ik.limits import Limits, project
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model

__all__ = ["aim"]

MODEL_UP = np.array([0.0, 1.0, 0.0])


def _unit(v: ArrayLike, name: str) -> Float:
    arr = as_vec3(v, name)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.linalg.norm(arr) < 1e-12:
        raise ValidationError(f"{name}: expected a non-zero finite 3-vector, got {v!r}")
    return arr / np.linalg.norm(arr)


def _goal(forward_model: Float, up_model: Float | None, direction: Float) -> tuple[Float, Float]:
    """The model-space rotation taking the current aim to ``direction``, and its angle."""
    n = np.linalg.norm(direction, axis=-1, keepdims=True)
    direction = np.where(n > 1e-12, direction / np.where(n > 0, n, 1.0), forward_model)
    delta = quat.from_two_vectors(forward_model, direction)
    if up_model is not None:
        # roll about the aim so the up axis lies in the plane of the aim and model +Y
        up_now = quat.rotate(delta, up_model)
        up_goal = MODEL_UP - np.einsum("...i,i->...", direction, MODEL_UP)[..., None] * direction
        g = np.linalg.norm(up_goal, axis=-1)
        up_now = up_now - np.einsum("...i,...i->...", up_now, direction)[..., None] * direction
        h = np.linalg.norm(up_now, axis=-1)
        ok = (g > 1e-9) & (h > 1e-9)
        cos = np.einsum("...i,...i->...", up_now, up_goal) / np.where(ok, g * h, 1.0)
        sin = np.einsum("...i,...i->...", np.cross(up_now, up_goal), direction)
        roll = np.where(ok, np.arctan2(sin / np.where(ok, g * h, 1.0), cos), 0.0)
        delta = quat.multiply(quat.from_axis_angle(direction, roll), delta)
    return delta, np.arctan2(
        np.linalg.norm(np.cross(forward_model, direction), axis=-1),
        np.einsum("...i,...i->...", forward_model, direction),
    )


def aim(
    skeleton: Skeleton,
    pose: Pose,
    joints: Sequence[int | str],
    target: ArrayLike,
    *,
    forward: ArrayLike = (0.0, 0.0, 1.0),
    up: ArrayLike | None = (0.0, 1.0, 0.0),
    weights: Sequence[float] | None = None,
    limits: Limits | None = None,
    tolerance: float = 1e-6,
) -> IKResult:
    """Turn ``joints`` so the last one's local ``forward`` axis points at ``target (..., 3)``.

    ``up`` (a local axis of the last joint, not parallel to ``forward``) is kept in the plane
    of the aim direction and model +Y, so the aim has no roll; ``None`` takes the shortest arc.
    ``weights`` (one per joint, >= 0, summing to 1; default equal) share the rotation.
    ``limits``: one entry per joint of ``joints`` or per skeleton joint, projected after each
    joint turns (with the rest rotations). ``positions`` holds the joints and, last, the point
    1 unit along the aim; ``error`` is the angle (radians) between the aim and the target
    direction, ``reached`` is ``error < tolerance``.
    """
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    idx = [skeleton.resolve(j) for j in joints]
    if not idx:
        raise ValidationError("joints: expected at least one joint, got none")
    for a, b in pairwise(idx):
        if a == b or a not in skeleton.ancestors(b):
            raise ValidationError(
                f"joints: expected each joint to be an ancestor of the next, got "
                f"{skeleton.names[a]!r} before {skeleton.names[b]!r}"
            )
    t = as_vec3(target, "target")
    if not np.all(np.isfinite(t)):
        raise ValidationError("target: expected finite numbers, got NaN or inf")
    fwd = _unit(forward, "forward")
    up_axis = None if up is None else _unit(up, "up")
    if up_axis is not None and np.linalg.norm(np.cross(fwd, up_axis)) < 1e-6:
        raise ValidationError(
            f"up: expected an axis not parallel to forward {forward!r}, got {up!r}"
        )
    w = np.full(len(idx), 1.0 / len(idx)) if weights is None else np.asarray(weights, float)
    if w.shape != (len(idx),) or np.any(w < 0) or abs(float(w.sum()) - 1.0) > 1e-6:
        raise ValidationError(
            f"weights: expected {len(idx)} fractions >= 0 summing to 1, got {weights!r}"
        )
    lims = _chain_limits(skeleton, limits, idx)
    batch = broadcast("aim", np.empty(pose.shape), t[..., 0])

    model = local_to_model(skeleton, pose)
    basis = model[..., :3, :3] / np.linalg.norm(model[..., :3, :3], axis=-2, keepdims=True)
    rot_model = np.broadcast_to(quat.from_matrix(basis), (*batch, len(skeleton), 4))
    pos = np.broadcast_to(model[..., :3, 3], (*batch, len(skeleton), 3))
    chain_pos = pos[..., idx, :].copy()
    chain_rot = rot_model[..., idx, :].copy()
    parents = [int(skeleton.parents[j]) for j in idx]
    parent_rot = np.stack(
        [rot_model[..., p, :] if p >= 0 else quat.identity(batch) for p in parents], axis=-2
    )
    local = np.empty((*batch, len(idx), 4))
    remaining = np.cumsum(w[::-1])[::-1]
    up_model = None
    for i, j in enumerate(idx):
        forward_model = quat.rotate(chain_rot[..., -1, :], fwd)
        if up_axis is not None:
            up_model = quat.rotate(chain_rot[..., -1, :], up_axis)
        delta, _ = _goal(forward_model, up_model, t - chain_pos[..., -1, :])
        frac = w[i] / remaining[i] if remaining[i] > 0 else 0.0
        step = quat.slerp(quat.identity(batch), delta, frac)
        new_local = quat.multiply(
            quat.conjugate(parent_rot[..., i, :]), quat.multiply(step, chain_rot[..., i, :])
        )
        if lims is not None:
            new_local = project(
                new_local[..., None, :], lims.select([i]), rest=skeleton.rest.rotation[[j]]
            )[..., 0, :]
        local[..., i, :] = new_local
        # the turn actually applied at joint i (after limits), moving everything below it
        applied = quat.multiply(
            quat.multiply(parent_rot[..., i, :], new_local), quat.conjugate(chain_rot[..., i, :])
        )
        origin = chain_pos[..., i, None, :]
        chain_pos[..., i:, :] = origin + quat.rotate(
            applied[..., None, :], chain_pos[..., i:, :] - origin
        )
        chain_rot[..., i:, :] = quat.multiply(applied[..., None, :], chain_rot[..., i:, :])
        parent_rot[..., i + 1 :, :] = quat.multiply(
            applied[..., None, :], parent_rot[..., i + 1 :, :]
        )
    forward_model = quat.rotate(chain_rot[..., -1, :], fwd)
    _, error = _goal(forward_model, None, t - chain_pos[..., -1, :])
    tip = chain_pos[..., -1, :] + forward_model
    return IKResult(
        rotations_local=local,
        positions=np.concatenate([chain_pos, tip[..., None, :]], axis=-2),
        reached=error < tolerance,
        error=error,
        iterations=np.zeros(batch, dtype=np.int32),
    )


def _chain_limits(skeleton: Skeleton, limits: Limits | None, idx: list[int]) -> Limits | None:
    if limits is None:
        return None
    if not isinstance(limits, Limits):
        raise ValidationError(f"limits: expected a Limits, got {type(limits).__name__}")
    if len(limits) == len(skeleton) and len(skeleton) != len(idx):
        return limits.select(idx)
    if len(limits) != len(idx):
        raise ValidationError(
            f"limits: expected {len(idx)} entries (one per joint) or {len(skeleton)}, "
            f"got {len(limits)}"
        )
    return limits
