"""Cyclic coordinate descent (CCD): one joint at a time, from the effector's parent to the root.

Each joint turns by the shortest arc that points the effector at the target as seen from the
joint; its local rotation is then projected onto the joint's limit and the rest of the chain
follows the rotation actually kept. Vectorized over the batch; elements stop when they reach
the target (or stop improving). See ``docs/ik.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float
from armatura.ik import _small
from armatura.ik.chain import (
    Constraint,
    Joint,
    Linkage,
    Problem,
    forward,
    goal_error,
    prepare_chains,
    resolve_chain,
    result,
    rotation_between,
    single,
    take,
)
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

if TYPE_CHECKING:
    from armatura.ik.limits import Limits

__all__ = ["ccd", "descend", "unfold"]


def ccd(
    skeleton: Skeleton,
    pose: Pose,
    chain: Sequence[Joint],
    target: ArrayLike,
    *,
    limits: Limits | None = None,
    tolerance: float | None = None,
    max_iterations: int = 100,
) -> IKResult:
    """Solve ``chain`` (root to effector, n joints) so the effector reaches ``target (..., 3)``.

    ``pose`` is the initial guess (any batch shape, broadcast against the targets). Returns
    the n-1 local rotations of the chain's joints above the effector, the n model positions of
    the chain, ``reached`` (error <= tolerance, default 1e-4 of the chain length), the error
    and the iterations used per element. An element stops when it is reached or when an
    iteration improves its error by less than 1e-6 of the tolerance (an unreachable target
    ends with the chain stretched toward it). Solved frame by frame from the last frame's
    pose, a target moving round a circle in 500 steps changes no joint by more than 10x the
    target's angular step between frames (tested).
    """
    joints = resolve_chain(skeleton, chain)
    one = single(skeleton, pose, joints, target, limits, tolerance, max_iterations)
    if one is not None:
        fast = _single(*one, int(max_iterations))
        if fast is not None:
            return fast
    problem = prepare_chains(
        skeleton, pose, [joints], target, None, limits, tolerance, max_iterations
    )
    link, cons = problem.link, problem.constraint
    local = unfold(link, link.local.copy(), problem.target[:, 0], cons, problem.tolerance)
    _, pos = forward(link, local)
    error = goal_error(problem, pos, np.array([joints.size - 1]))
    iterations = np.zeros(error.shape, dtype=np.int32)
    descend(problem, local, pos, error, iterations, error > problem.tolerance, max_iterations)
    return result(problem, local, pos, error, iterations)


def descend(
    problem: Problem,
    local: Float,
    pos: Float,
    error: Float,
    iterations: NDArray[np.int32],
    active: NDArray[np.bool_],
    max_iterations: int,
) -> None:
    """CCD sweeps on the ``active`` elements of a chain problem, updating ``local``, ``pos``,
    ``error`` and ``iterations`` in place (arrays the solver owns). A hinge turns about its
    axis only (the exact minimizer of the effector distance over that joint), other joints
    by the shortest arc, then projected onto their limit."""
    link, cons = problem.link, problem.constraint
    m = local.shape[1] - 1
    effector = np.array([m])
    done = ~active
    rot, _ = forward(link, local)
    for _ in range(max_iterations):
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        sub = take(link, rows)
        q, r, p = local[rows], rot[rows], pos[rows]
        goal = problem.target[rows, 0]
        for k in range(m - 1, -1, -1):
            parent = sub.anchor_rotation[:, 0] if k == 0 else r[:, k - 1]
            arm, want = p[:, m] - p[:, k], goal - p[:, k]
            hinge = cons.hinge_axis(k)
            if hinge is not None:  # turn about the hinge only: the exact 1-dof minimizer
                axis = quat.rotate(parent, hinge)
                arm = arm - np.einsum("ni,ni->n", arm, axis)[:, None] * axis
                want = want - np.einsum("ni,ni->n", want, axis)[:, None] * axis
            turn = rotation_between(arm, want)
            wanted = quat.multiply(quat.conjugate(parent), quat.multiply(turn, r[:, k]))
            new_local = cons.one(k, wanted)
            new_model = quat.multiply(parent, new_local)
            kept = quat.multiply(new_model, quat.conjugate(r[:, k]))
            q[:, k] = new_local
            r[:, k:] = quat.multiply(kept[:, None], r[:, k:])
            rest = p[:, k + 1 :] - p[:, k, None]
            p[:, k + 1 :] = p[:, k, None] + quat.rotate(kept[:, None], rest)
        q[:, :m] = quat.normalize(q[:, :m])
        r, p = forward(sub, q)  # exact bone lengths: no drift from the incremental updates
        new_error = goal_error(problem, p, effector, rows)
        stalled = np.abs(error[rows] - new_error) <= 1e-6 * problem.tolerance[rows]
        local[rows], rot[rows], pos[rows] = q, r, p
        error[rows] = new_error
        iterations[rows] += 1
        done[rows] = (new_error <= problem.tolerance[rows]) | stalled


def unfold(link: Linkage, local: Float, goal: Float, constraint: Constraint, tol: Float) -> Float:
    """Bend straight chains whose target lies on their line, within reach but not reached (a
    stationary point of every solver: no rotation moves the effector along the line), by
    0.1 rad per joint about one axis perpendicular to the line; others are left unchanged."""
    rot, pos = forward(link, local)
    line = pos[:, -1] - pos[:, 0]
    size = np.linalg.norm(line, axis=-1)
    m = local.shape[1] - 1
    bones = pos[:, 1:] - pos[:, :-1]
    across = np.linalg.norm(np.cross(bones, line[:, None]), axis=-1).max(axis=-1)
    aim_off = np.linalg.norm(np.cross(goal - pos[:, 0], line), axis=-1)
    scale = size * link.total_length()
    reach = np.linalg.norm(goal - pos[:, 0], axis=-1) < link.total_length() - tol
    missed = np.linalg.norm(goal - pos[:, -1], axis=-1) > tol
    flat = (across <= 1e-9 * scale) & (aim_off <= 1e-9 * scale) & (size > 0)
    stuck = flat & reach & missed
    if not np.any(stuck):
        return local
    out = local.copy()
    unit = line[stuck] / size[stuck, None]
    pick = np.eye(3)[np.argmin(np.abs(unit), axis=-1)]
    axis = np.cross(unit, pick)
    for k in range(m):  # the axis in each joint's own frame: the same model axis for all
        inv = quat.conjugate(rot[stuck, k])
        turn = quat.from_axis_angle(quat.rotate(inv, axis), 0.1)
        out[stuck, k] = quat.multiply(local[stuck, k], turn)
    if constraint.active:
        out[stuck, :m] = constraint.all(out[stuck, :m])
    return out


def _single(
    chain: _small.Chain, goal: _small.Vec, tol: float, max_iterations: int
) -> IKResult | None:
    """:func:`ccd` of one chain, one target, no limits, in Python floats. In a sweep, joint k
    sees its own and its parent's model rotation and its position as they were when the sweep
    began (only the joints below k have moved), so only the effector is carried from joint to
    joint: the shortest arc puts it on the ray from joint k to the goal, at its distance from
    joint k. The local rotations and the forward kinematics after each sweep are those of the
    batched path. None for a straight chain with the target on its line (:func:`unfold`'s
    case, left to the batched path)."""
    S = _small
    local = list(chain.local)
    rot, pos = chain.forward(local)
    if S.unfold_stuck(chain, pos, goal, tol):
        return None
    m = len(local) - 1
    error = S.norm(S.sub(goal, pos[m]))
    iterations = 0
    done = not error > tol
    sqrt = math.sqrt
    for _ in range(max_iterations):
        if done:
            break
        q = list(local)
        end = pos[m]
        for k in range(m - 1, -1, -1):
            px, py, pz, pw = chain.anchor if k == 0 else rot[k - 1]
            pk = pos[k]
            ax, ay, az = end[0] - pk[0], end[1] - pk[1], end[2] - pk[2]
            wx, wy, wz = goal[0] - pk[0], goal[1] - pk[1], goal[2] - pk[2]
            arm2, want2 = ax * ax + ay * ay + az * az, wx * wx + wy * wy + wz * wz
            turned = None
            if arm2 > 1e-300 and want2 > 1e-300:  # S.turn_by written out
                na, nw = sqrt(arm2), sqrt(want2)
                ux, uy, uz = ax / na, ay / na, az / na
                vx, vy, vz = wx / nw, wy / nw, wz / nw
                c = ux * vx + uy * vy + uz * vz
                dx, dy, dz = vx - c * ux, vy - c * uy, vz - c * uz
                x, y, z = uy * dz - uz * dy, uz * dx - ux * dz, ux * dy - uy * dx
                w = (x * x + y * y + z * z) / (1.0 + abs(c)) if c < 0 else 1.0 + c
                if w >= 1e-200:
                    n = sqrt(x * x + y * y + z * z + w * w)
                    x, y, z, w = x / n, y / n, z / n, w / n
                    rx, ry, rz, rw = rot[k]
                    turned = (
                        w * rx + x * rw + y * rz - z * ry,
                        w * ry - x * rz + y * rw + z * rx,
                        w * rz + x * ry - y * rx + z * rw,
                        w * rw - x * rx - y * ry - z * rz,
                    )
            if turned is None:
                turned = S.turn_by((ax, ay, az), (wx, wy, wz), rot[k])
            bx, by, bz, bw = turned
            # conj(parent) * turn * r[k]: the joint's new local rotation
            q[k] = (
                pw * bx - px * bw - py * bz + pz * by,
                pw * by + px * bz - py * bw - pz * bx,
                pw * bz - px * by + py * bx - pz * bw,
                pw * bw + px * bx + py * by + pz * bz,
            )
            # the turn puts the effector on the ray to the goal, at its distance from joint k
            if arm2 > 1e-300 and want2 > 1e-300:
                f = sqrt(arm2) / sqrt(want2)
                end = (pk[0] + wx * f, pk[1] + wy * f, pk[2] + wz * f)
        for k in range(m):
            q[k] = S.qnormalize(q[k])
        rot, pos = chain.forward(q)
        new_error = S.norm(S.sub(goal, pos[m]))
        stalled = abs(error - new_error) <= 1e-6 * tol
        local, error = q, new_error
        iterations += 1
        done = new_error <= tol or stalled
    return S.chain_result(local, pos, error, tol, iterations)
