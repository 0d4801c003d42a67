"""FABRIK on a tree with several end effectors (Aristidou & Lasenby 2011, sec. 5).

The tree is the union of the paths from ``root`` to every effector. Backward pass: from the
leaves up, every joint is placed on the line to its old position at bone length from each of
its children; a *sub-base* (a joint with several children in the tree) takes the centroid of
its children's proposals (and of its own target when it is an effector too). Forward pass:
from the fixed root down, each joint's local rotation turns its children toward their
backward positions: a swing for one child (:func:`~armatura.ik.chain.aim`, twist kept), the
best-fit rotation (Kabsch) of all its child offsets for a sub-base, since a real skeleton
holds its branches rigidly. Each joint is then projected onto its limit before its children
are placed, so the result keeps bone lengths, branch offsets and limits exactly.
See ``docs/ik.md``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, broadcast
from armatura.errors import ValidationError
from armatura.ik.chain import (
    Joint,
    Linkage,
    Problem,
    aim,
    forward,
    goal_error,
    prepare,
    result,
    rotation_between,
    take,
    targets,
)
from armatura.ik.limits import Limits
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

__all__ = ["fabrik_tree"]


def _unit(v: Float) -> Float:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    return v / np.where(n > 0, n, 1.0)[..., None]


def _fit(current: Float, wanted: Float) -> Float:
    """Rotations ``(n, 4)`` best taking the vectors ``current (n, c, 3)`` onto ``wanted``."""
    h = np.einsum("nci,ncj->nij", current, wanted)
    u, s, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, 1, 2) @ np.swapaxes(u, 1, 2)))
    fix = np.ones((h.shape[0], 3))
    fix[:, 2] = np.where(d == 0, 1.0, d)
    rot = np.swapaxes(vt, 1, 2) @ (fix[:, :, None] * np.swapaxes(u, 1, 2))
    fitted = quat.from_matrix(rot)
    flat = s[:, 1] <= 1e-9 * s[:, 0]  # collinear offsets: the twist is free, keep it (swing)
    swing = rotation_between(current[:, 0], wanted[:, 0])
    return np.where(flat[:, None], swing, fitted)


def _iterate(
    problem: Problem,
    sub: Linkage,
    q: Float,
    p: Float,
    goal: Float,
    children: list[NDArray[np.intp]],
    effector_of: dict[int, int],
) -> Float:
    """One backward + forward pass on the rows of ``sub``; returns the new local rotations."""
    kk = q.shape[1]
    acc = np.zeros_like(p)
    count = np.zeros(kk)
    new = p.copy()
    for k in range(kk - 1, 0, -1):  # backward: children before parents (increasing indices)
        if k in effector_of:
            acc[:, k] += goal[:, effector_of[k]]
            count[k] += 1
        new[:, k] = acc[:, k] / count[k]
        par = int(sub.parent[k])
        length = np.linalg.norm(sub.offsets[:, k], axis=-1)[:, None]
        acc[:, par] += new[:, k] + length * _unit(p[:, par] - new[:, k])
        count[par] += 1
    out = q.copy()
    model = np.empty_like(q)
    at = p.copy()
    solved = set(sub.solved.tolist())
    for k in range(kk):  # forward: from the fixed root, each joint within its limit
        par = int(sub.parent[k])
        parent = sub.anchor_rotation[:, k] if par < 0 else model[:, par]
        kids = children[k]
        if k in solved:
            inv = quat.conjugate(parent)
            wanted = quat.rotate(inv[:, None], new[:, kids] - at[:, k, None])
            if kids.size == 1:
                qk = aim(q[:, k], sub.offsets[:, kids[0]], wanted[:, 0])
            else:
                now = quat.rotate(q[:, k, None], sub.offsets[:, kids])
                length = np.linalg.norm(sub.offsets[:, kids], axis=-1)[..., None]
                qk = quat.multiply(_fit(now, _unit(wanted) * length), q[:, k])
            s = int(np.flatnonzero(sub.solved == k)[0])
            qk = problem.constraint.one(s, qk)
            out[:, k] = qk * np.where(quat.dot(qk, q[:, k]) < 0, -1.0, 1.0)[:, None]
        model[:, k] = quat.multiply(parent, out[:, k])
        for c in kids:
            at[:, c] = at[:, k] + quat.rotate(model[:, k], sub.offsets[:, c])
    return out


def fabrik_tree(
    skeleton: Skeleton,
    pose: Pose,
    effectors: Mapping[Joint, ArrayLike],
    *,
    root: Joint | None = None,
    limits: Limits | None = None,
    tolerance: float | None = None,
    max_iterations: int = 100,
) -> IKResult:
    """Reach every ``effectors[joint] = target (..., 3)`` at once with FABRIK on a tree.

    ``root`` (default: the skeleton root above the effectors) stays fixed; the solved joints
    are every joint of the tree with a child in it (increasing skeleton order, the leaves'
    own rotations are untouched), ``positions (..., K, 3)`` are all K tree joints (increasing
    order). ``error`` is the largest effector distance, ``reached`` needs every effector within
    ``tolerance`` (default 1e-4 of the tree's total bone length). Conflicting targets end as a
    compromise with ``reached`` False. Elements stop when reached or when the error improves
    by less than 1e-6 of the tolerance in an iteration.
    """
    if not isinstance(effectors, Mapping) or not effectors:
        raise ValidationError(
            f"effectors: expected a non-empty mapping joint -> target, got {effectors!r}"
        )
    ends = [skeleton.resolve(j) for j in effectors]
    if len(set(ends)) != len(ends):
        raise ValidationError(f"effectors: expected distinct joints, got {list(effectors)}")
    goals = [targets(t, f"target of effector {j!r}") for j, t in effectors.items()]
    batch = broadcast("effectors", *(g[..., 0] for g in goals))
    stacked = np.stack([np.broadcast_to(g, (*batch, 3)) for g in goals], axis=-2)
    top = (
        ([*skeleton.ancestors(ends[0])] or [ends[0]])[-1]
        if root is None
        else skeleton.resolve(root)
    )
    paths = [skeleton.chain(top, e) for e in ends]
    for e, path in zip(ends, paths, strict=True):
        if len(path) < 2:
            raise ValidationError(
                f"root: expected an ancestor of effector {skeleton.names[e]!r}, got itself"
            )
    joints = sorted({j for path in paths for j in path})
    solved = sorted({j for path in paths for j in path[:-1]})
    problem = prepare(
        skeleton, pose, joints, solved, stacked, len(ends), limits, tolerance, max_iterations
    )
    link = problem.link
    index = {int(j): k for k, j in enumerate(link.joints)}
    eff = np.array([index[e] for e in ends], dtype=np.intp)
    effector_of = {int(k): g for g, k in enumerate(eff)}
    children = [np.flatnonzero(link.parent == k) for k in range(link.joints.size)]
    local = link.local.copy()
    if problem.constraint.active:
        local[:, link.solved] = problem.constraint.all(local[:, link.solved])
    _, pos = forward(link, local)
    error = goal_error(problem, pos, eff)
    done = error <= problem.tolerance
    iterations = np.zeros(error.shape, dtype=np.int32)
    for _ in range(max_iterations):
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        sub = take(link, rows)
        q = _iterate(
            problem, sub, local[rows], pos[rows], problem.target[rows], children, effector_of
        )
        q[:, link.solved] = quat.normalize(q[:, link.solved])
        _, p = forward(sub, q)
        new_error = goal_error(problem, p, eff, rows)
        stalled = np.abs(error[rows] - new_error) <= 1e-6 * problem.tolerance[rows]
        local[rows], pos[rows] = q, p
        error[rows] = new_error
        iterations[rows] += 1
        done[rows] = (new_error <= problem.tolerance[rows]) | stalled
    return result(problem, local, pos, error, iterations)
