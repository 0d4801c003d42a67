"""Joint positions back to local rotations: :func:`positions_to_rotations`.

Position-based solvers (FABRIK, the tree solver, retargeting from markers) produce joint
positions; a skinned mesh needs local rotations. Each joint gets the *minimal* change of its
current rotation (a swing, ``from_two_vectors`` applied to it) that points its bone at the
solved child position, so the twist about the bone is kept; the joints are visited from the
chain root down, each in the frame of its already-solved parent. With ``previous`` (the last
frame's rotations) the swing starts from the previous rotation instead (the closest rotation to
it that points the bone right) and the quaternion sign follows it, so consecutive frames never
flip between ``q`` and ``-q`` or jump a quadrant. See ``docs/ik.md``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, broadcast
from armatura.errors import ValidationError
from armatura.ik.chain import Constraint, Joint, Linkage, aim, as_batch, linkage, resolve_chain
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

__all__ = ["positions_to_rotations"]


def aim_chain(
    link: Linkage,
    local: Float,
    positions: Float,
    *,
    previous: Float | None = None,
    constraint: Constraint | None = None,
) -> Float:
    """Local rotations ``(N, n, 4)`` of a chain linkage pointing each bone at ``positions``.

    ``local`` gives the twist (the starting rotation of each swing) unless ``previous``
    ``(N, n - 1, 4)`` is given; ``constraint`` projects each joint before its child is solved.
    The effector's rotation (the last) is copied from ``local``.
    """
    out = local.copy()
    parent = link.anchor_rotation[:, 0]
    for i in range(local.shape[1] - 1):
        base = local[:, i] if previous is None else previous[:, i]
        direction = quat.rotate(quat.conjugate(parent), positions[:, i + 1] - positions[:, i])
        if constraint is None:
            q = aim(base, link.offsets[:, i + 1], direction)
        else:
            q = constraint.aim(i, base, link.offsets[:, i + 1], direction)
        if previous is not None:
            q = q * np.where(quat.dot(q, previous[:, i]) < 0, -1.0, 1.0)[:, None]
        out[:, i] = q
        parent = quat.multiply(parent, q)
    return out


def positions_to_rotations(
    skeleton: Skeleton,
    pose: Pose,
    chain: Sequence[Joint],
    positions: ArrayLike,
    *,
    previous: ArrayLike | None = None,
) -> Float:
    """Local rotations ``(..., n - 1, 4)`` of ``chain`` that put its bones along ``positions``.

    ``positions (..., n, 3)`` are model-space targets for the chain joints (only the bone
    directions matter: the chain root stays where ``pose`` puts it and bone lengths stay the
    skeleton's). For each joint from the root down, the result is ``from_two_vectors(current
    bone direction, solved direction) * current`` in the frame of the parent's *solved* model
    rotation, where "current" is the joint's rotation in ``pose`` (keeping its twist) or, when
    ``previous (..., n - 1, 4)`` is given, the previous frame's rotation, whose hemisphere the
    result also takes (``dot(result, previous) >= 0``). A zero-length solved bone keeps the
    current rotation. Everything broadcasts over the batch axes of ``pose``, ``positions`` and
    ``previous``.
    """
    joints = resolve_chain(skeleton, chain)
    n = joints.size
    pos = as_float(positions, "positions", (3,))
    if pos.ndim < 2 or pos.shape[-2] != n:
        raise ValidationError(f"positions: expected shape (..., {n}, 3), got {pos.shape}")
    if not np.all(np.isfinite(pos)):
        raise ValidationError("positions: expected finite numbers, got NaN or inf")
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    shapes = [np.empty(pose.shape), np.empty(pos.shape[:-2])]
    prev = None
    if previous is not None:
        prev = as_float(previous, "previous", (4,))
        if prev.ndim < 2 or prev.shape[-2] != n - 1:
            raise ValidationError(f"previous: expected shape (..., {n - 1}, 4), got {prev.shape}")
        shapes.append(np.empty(prev.shape[:-2]))
    batch = broadcast("positions_to_rotations", *shapes)
    link = linkage(skeleton, pose, list(joints), list(joints[:-1]), batch)
    flat_pos = as_batch(pos, "positions", batch, (n, 3))
    flat_prev = None if prev is None else as_batch(prev, "previous", batch, (n - 1, 4))
    out = aim_chain(link, link.local, flat_pos, previous=flat_prev)
    return out[:, : n - 1].reshape(*batch, n - 1, 4)
