"""FABRIK (Aristidou & Lasenby 2011) with joint limits applied inside both reaching passes.

The passes move positions as in the paper, but each bone is carried with its model rotation,
so a joint limit (any kind of :mod:`armatura.ik.limits`) is enforced as an *orientational*
constraint at the joint where the paper enforces its cone:

- backward (effector to root): bone i is swung toward the new position of joint i + 1; the
  local rotation of joint i + 1 relative to it is projected onto joint i + 1's limit and
  bone i is re-derived from the (already placed) bone i + 1 and that allowed rotation;
- forward (root to effector): joint i's local rotation is the swing of the backward pass's
  bone i into the frame of its solved parent (:func:`~armatura.ik.chain.aim`), projected onto
  joint i's limit, and joint i + 1 is placed by that rotation.

The forward pass builds the returned rotations, so the result always satisfies the limits and
keeps the bone lengths exactly; the root never moves. See ``docs/ik.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.ik import _small
from armatura.ik.ccd import descend, unfold
from armatura.ik.chain import (
    Joint,
    Linkage,
    Problem,
    as_batch,
    forward,
    goal_error,
    prepare_chains,
    resolve_chain,
    result,
    rotation_between,
    single,
    take,
)
from armatura.ik.reconstruct import aim_chain
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

if TYPE_CHECKING:
    from armatura.ik.limits import Limits

__all__ = ["fabrik"]

#: over-relaxation factor of the accelerated step (see :func:`fabrik`)
OMEGA = 2.0


def _unit(v: Float) -> Float:
    n = np.sqrt(np.einsum("...i,...i->...", v, v))
    return v / np.where(n > 0, n, 1.0)[..., None]


def _iterate(problem: Problem, sub: Linkage, q: Float, r: Float, p: Float, goal: Float) -> Float:
    """One backward + forward pass on rows ``sub`` of a problem with joint limits (each bone
    within its limit as it is placed); returns the new local rotations."""
    cons = problem.constraint
    m = q.shape[1] - 1
    off = sub.offsets
    new = p.copy()
    model = r.copy()
    new[:, m] = goal
    for i in range(m - 1, -1, -1):  # backward: bone i hangs from the placed joint i + 1
        bone = quat.rotate(model[:, i], off[:, i + 1])
        swing = rotation_between(bone, new[:, i + 1] - p[:, i])
        model[:, i] = quat.multiply(swing, model[:, i])
        if i < m - 1:
            child = quat.multiply(quat.conjugate(model[:, i]), model[:, i + 1])
            allowed = cons.one(i + 1, child)
            model[:, i] = quat.multiply(model[:, i + 1], quat.conjugate(allowed))
        new[:, i] = new[:, i + 1] - quat.rotate(model[:, i], off[:, i + 1])
    out = q.copy()
    parent = sub.anchor_rotation[:, 0]
    at = p[:, 0]
    for i in range(m):  # forward: from the fixed root, each joint within its limit
        base = quat.multiply(quat.conjugate(parent), model[:, i])
        direction = quat.rotate(quat.conjugate(parent), new[:, i + 1] - at)
        out[:, i] = cons.aim(i, base, off[:, i + 1], direction)
        parent = quat.multiply(parent, out[:, i])
        at = at + quat.rotate(parent, off[:, i + 1])
    # the hemisphere of the previous iterate: no sign flips in the output
    sign = np.where(np.einsum("nki,nki->nk", out[:, :m], q[:, :m]) < 0, -1.0, 1.0)
    out[:, :m] *= sign[..., None]
    return out


def _iterate_positions(lengths: Float, p: Float, goal: Float) -> Float:
    """One backward + forward pass on joint positions ``p (R, n, 3)`` with bone lengths
    ``lengths (R, n)`` (``lengths[:, k]`` the bone ending at joint k): each joint placed on
    the line to its neighbour at the bone's length; a bone whose line vanishes keeps its
    direction. The root stays."""
    m = p.shape[1] - 1
    new = p.copy()
    back = np.empty_like(p[:, :m])
    new[:, m] = goal
    for i in range(m - 1, -1, -1):  # backward: joint i on the line to the placed joint i + 1
        d = new[:, i + 1] - p[:, i]
        dd = np.einsum("ni,ni->n", d, d)
        ok = dd > 1e-300
        f = lengths[:, i + 1] / np.sqrt(np.where(ok, dd, 1.0))
        b = np.where(ok[:, None], d * f[:, None], p[:, i + 1] - p[:, i])
        back[:, i] = b
        new[:, i] = new[:, i + 1] - b
    return _place(lengths, new, back, p[:, 0])


def _place(lengths: Float, along: Float, keep: Float, root: Float) -> Float:
    """The forward pass: the chain from ``root``, each bone at its length toward
    ``along[:, i + 1]`` from the joint placed before it, or as ``keep[:, i]`` where that line
    vanishes."""
    m = along.shape[1] - 1
    out = np.empty_like(along)
    out[:, 0] = at = root
    for i in range(m):
        d = along[:, i + 1] - at
        dd = np.einsum("ni,ni->n", d, d)
        ok = dd > 1e-300
        f = lengths[:, i + 1] / np.sqrt(np.where(ok, dd, 1.0))
        at = at + np.where(ok[:, None], d * f[:, None], keep[:, i])
        out[:, i + 1] = at
    return out


def _restore(lengths: Float, points: Float, keep: Float) -> Float:
    """The chain from ``points[:, 0]`` with each bone at its length along ``points[:, i + 1]
    - points[:, i]`` (as :func:`~armatura.ik.reconstruct.aim_chain` turns it), or as
    ``keep[:, i]`` where that difference vanishes: the over-relaxed step's positions."""
    d = points[:, 1:] - points[:, :-1]
    dd = np.einsum("nki,nki->nk", d, d)
    ok = dd > 1e-300
    f = lengths[:, 1:] / np.sqrt(np.where(ok, dd, 1.0))
    steps = np.where(ok[..., None], d * f[..., None], keep)
    return np.concatenate([points[:, :1], points[:, :1] + np.cumsum(steps, axis=1)], axis=1)


def _solve_positions(
    problem: Problem,
    pos: Float,
    goal: Float,
    error: Float,
    done: NDArray[np.bool_],
    iterations: NDArray[np.int32],
    max_iterations: int,
) -> NDArray[np.intp]:
    """FABRIK without limits on positions, in place on ``pos``, ``error``, ``done`` and
    ``iterations`` (each pass over-relaxed as in :func:`fabrik`); returns the rows that
    moved."""
    lengths_all = problem.link.lengths
    effector = np.array([pos.shape[1] - 1])
    moved = np.zeros(pos.shape[0], dtype=bool)
    for _ in range(max_iterations):
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        lengths, was = lengths_all[rows], pos[rows]
        p = _iterate_positions(lengths, was, goal[rows])
        new_error = goal_error(problem, p, effector, rows)
        pb = _restore(lengths, was + OMEGA * (p - was), p[:, 1:] - p[:, :-1])
        bold_error = goal_error(problem, pb, effector, rows)
        better = bold_error < new_error
        p[better] = pb[better]
        new_error = np.minimum(new_error, bold_error)
        stalled = np.abs(error[rows] - new_error) <= 1e-6 * problem.tolerance[rows]
        pos[rows], error[rows] = p, new_error
        iterations[rows] += 1
        moved[rows] = True
        done[rows] = (new_error <= problem.tolerance[rows]) | stalled
    return np.flatnonzero(moved)


def fabrik(
    skeleton: Skeleton,
    pose: Pose,
    chain: Sequence[Joint],
    target: ArrayLike,
    *,
    limits: Limits | None = None,
    tolerance: float | None = None,
    max_iterations: int = 100,
    initial: ArrayLike | None = None,
) -> IKResult:
    """Solve ``chain`` (root to effector, n joints) for ``target (..., 3)`` by FABRIK.

    ``pose`` is the initial guess and gives each joint's twist; ``initial (..., n, 3)`` (the
    previous frame's solved positions) replaces its bone directions as the starting guess,
    converted by :func:`~armatura.ik.reconstruct.positions_to_rotations` and projected onto
    the limits. The result holds the n-1 local rotations above the effector and the n chain
    positions. Without limits the passes move the joint positions alone (the algorithm as
    Aristidou & Lasenby state it) and the rotations are built once, at the end: ``pose``'s
    (or ``initial``'s) rotations aimed at the solved positions, each bone by the shortest arc
    in its solved parent's frame (:func:`~armatura.ik.reconstruct.aim_chain`), so no twist
    builds up over the iterations. With limits each pass also turns and projects the joints.
    A target farther than the chain length from the root is unreachable: without limits the
    chain is stretched straight toward it in one pass (``reached`` False); with limits the
    passes run until the error stops improving. Elements stop when reached, or
    when an iteration changes the error by less than 1e-6 of the tolerance. Each iteration
    also tries an over-relaxed step (:data:`OMEGA`) and keeps it when better. With limits,
    elements still unreached finish with up to ``max_iterations`` CCD sweeps
    (:func:`~armatura.ik.ccd.descend`: a constrained FABRIK fixed point need not be the closest
    feasible pose), counted in ``iterations``.

    Smooth paths: solved frame by frame with ``initial`` = the last frame's positions and
    ``pose`` = the last frame's pose, a target moving round a circle in 500 steps changes no
    joint by more than 10x the target's angular step between frames (tested), with no sign
    flips.
    """
    joints = resolve_chain(skeleton, chain)
    if initial is None:
        one = single(skeleton, pose, joints, target, limits, tolerance, max_iterations)
        if one is not None:
            fast = _single(*one, int(max_iterations))
            if fast is not None:
                return fast
    problem = prepare_chains(
        skeleton, pose, [joints], target, None, limits, tolerance, max_iterations
    )
    link, cons = problem.link, problem.constraint
    n = joints.size
    local = link.local.copy()
    if initial is not None:
        start = as_float(initial, "initial", (3,))
        if start.ndim < 2 or start.shape[-2] != n:
            raise ValidationError(f"initial: expected shape (..., {n}, 3), got {start.shape}")
        if not np.all(np.isfinite(start)):
            raise ValidationError("initial: expected finite numbers, got NaN or inf")
        flat = as_batch(start, "initial", link.batch, (n, 3))
        local = aim_chain(link, local, flat, constraint=cons)
    elif cons.active:
        local[:, : n - 1] = cons.all(local[:, : n - 1])
    local = unfold(link, local, problem.target[:, 0], cons, problem.tolerance)
    rot, pos = forward(link, local)
    effector = np.array([n - 1])
    goal = problem.target[:, 0]
    error = goal_error(problem, pos, effector)
    done = error <= problem.tolerance
    iterations = np.zeros(error.shape, dtype=np.int32)
    far = np.linalg.norm(goal - pos[:, 0], axis=-1) > link.total_length()
    if not cons.active and max_iterations > 0 and np.any(far & ~done):
        rows = np.flatnonzero(far & ~done)  # stretch: every bone along root -> target
        line = (
            pos[rows, :1]
            + _unit(goal[rows] - pos[rows, 0])[:, None]
            * np.cumsum(
                np.concatenate([np.zeros((rows.size, 1)), link.lengths[rows, 1:]], axis=1), axis=1
            )[..., None]
        )
        local[rows] = aim_chain(take(link, rows), local[rows], line)
        rot[rows], pos[rows] = forward(take(link, rows), local[rows])
        error[rows] = goal_error(problem, pos[rows], effector, rows)
        iterations[rows] = 1
        done[rows] = True
    if not cons.active:
        moved = _solve_positions(problem, pos, goal, error, done, iterations, max_iterations)
        local[moved] = aim_chain(take(link, moved), local[moved], pos[moved])
        return result(problem, local, pos, error, iterations)
    for _ in range(max_iterations):
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        sub = take(link, rows)
        q = _iterate(problem, sub, local[rows], rot[rows], pos[rows], goal[rows])
        q[:, : n - 1] = quat.normalize(q[:, : n - 1])
        r, p = forward(sub, q)
        new_error = goal_error(problem, p, effector, rows)
        # over-relaxation: the iterates converge linearly (slowly as the chain straightens);
        # a step of OMEGA times the last displacement, re-fitted to the chain, wins often
        bold = aim_chain(sub, q, pos[rows] + OMEGA * (p - pos[rows]), constraint=cons)
        rb, pb = forward(sub, bold)
        bold_error = goal_error(problem, pb, effector, rows)
        better = bold_error < new_error
        q[better], r[better], p[better] = bold[better], rb[better], pb[better]
        new_error = np.minimum(new_error, bold_error)
        stalled = np.abs(error[rows] - new_error) <= 1e-6 * problem.tolerance[rows]
        local[rows], rot[rows], pos[rows] = q, r, p
        error[rows] = new_error
        iterations[rows] += 1
        done[rows] = (new_error <= problem.tolerance[rows]) | stalled
    if cons.active:  # limits: FABRIK's fixed points are not minima; finish by descent
        descend(problem, local, pos, error, iterations, error > problem.tolerance, max_iterations)
    return result(problem, local, pos, error, iterations)


def _aim_chain_s(
    chain: _small.Chain, local: list[_small.Quat], positions: list[_small.Vec]
) -> tuple[list[_small.Quat], list[_small.Quat]]:
    """:func:`armatura.ik.reconstruct.aim_chain` of one chain, without limits; and the model
    rotations of the result (the parent frames it builds). In model space: with ``P`` the
    solved parent frame, ``P * aim(q, offset, conj(P) * d) = rotation_between(P q offset, d)
    * P q``; the local rotation is ``conj(P)`` times that, in ``q``'s hemisphere."""
    out = list(local)
    model = []
    offsets = chain.offsets
    turn_by = _small.turn_by
    px, py, pz, pw = chain.anchor
    for i in range(len(local) - 1):
        a, b = positions[i], positions[i + 1]
        qx, qy, qz, qw = local[i]
        # the frame before the aim, P * q, and the bone it carries
        x = pw * qx + px * qw + py * qz - pz * qy
        y = pw * qy - px * qz + py * qw + pz * qx
        z = pw * qz + px * qy - py * qx + pz * qw
        w = pw * qw - px * qx - py * qy - pz * qz
        ox, oy, oz = offsets[i + 1]
        tx, ty, tz = 2.0 * (y * oz - z * oy), 2.0 * (z * ox - x * oz), 2.0 * (x * oy - y * ox)
        bone = (ox + w * tx + (y * tz - z * ty), oy + w * ty + (z * tx - x * tz),
                oz + w * tz + (x * ty - y * tx))  # fmt: skip
        frame = turn_by(bone, (b[0] - a[0], b[1] - a[1], b[2] - a[2]), (x, y, z, w))
        bx, by, bz, bw = frame
        x = pw * bx - px * bw - py * bz + pz * by
        y = pw * by + px * bz - py * bw - pz * bx
        z = pw * bz - px * by + py * bx - pz * bw
        w = pw * bw + px * bx + py * by + pz * bz
        if x * qx + y * qy + z * qz + w * qw < 0:
            x, y, z, w = -x, -y, -z, -w
        out[i] = (x, y, z, w)
        model.append(frame)
        px, py, pz, pw = frame
    model.append(_small.qmul((px, py, pz, pw), local[-1]))
    return out, model


def _iterate_p(chain: _small.Chain, p: list[_small.Vec], goal: _small.Vec) -> list[_small.Vec]:
    """:func:`_iterate_positions` of one chain on Python floats."""
    sqrt = math.sqrt
    lengths = chain.lengths
    m = len(p) - 1
    new = list(p)
    back: list[_small.Vec] = [(0.0, 0.0, 0.0)] * m
    new[m] = tx, ty, tz = goal
    for i in range(m - 1, -1, -1):
        px, py, pz = p[i]
        dx, dy, dz = tx - px, ty - py, tz - pz
        dd = dx * dx + dy * dy + dz * dz
        if dd > 1e-300:
            f = lengths[i + 1] / sqrt(dd)
            dx, dy, dz = dx * f, dy * f, dz * f
        else:
            nx, ny, nz = p[i + 1]
            dx, dy, dz = nx - px, ny - py, nz - pz
        back[i] = (dx, dy, dz)
        tx, ty, tz = tx - dx, ty - dy, tz - dz
        new[i] = (tx, ty, tz)
    return _place_s(chain, new, back, p[0])


def _place_s(
    chain: _small.Chain, along: list[_small.Vec], keep: list[_small.Vec], root: _small.Vec
) -> list[_small.Vec]:
    """:func:`_place` of one chain on Python floats."""
    return _chain_s(chain, along, keep, root, placed=True)


def _restore_s(
    chain: _small.Chain, points: list[_small.Vec], keep: list[_small.Vec]
) -> list[_small.Vec]:
    """:func:`_restore` of one chain on Python floats."""
    return _chain_s(chain, points, keep, points[0], placed=False)


def _chain_s(
    chain: _small.Chain,
    points: list[_small.Vec],
    keep: list[_small.Vec],
    root: _small.Vec,
    *,
    placed: bool,
) -> list[_small.Vec]:
    """The chain from ``root``, bone ``i`` at its length along the line to ``points[i + 1]``
    from the joint just placed (``placed``: FABRIK's forward pass) or from ``points[i]``
    (the over-relaxed step's positions), or as ``keep[i]`` where that line vanishes."""
    sqrt = math.sqrt
    lengths = chain.lengths
    ax, ay, az = root
    out = [root]
    for i in range(len(points) - 1):
        px, py, pz = (ax, ay, az) if placed else points[i]
        bx, by, bz = points[i + 1]
        dx, dy, dz = bx - px, by - py, bz - pz
        dd = dx * dx + dy * dy + dz * dz
        if dd > 1e-300:
            f = lengths[i + 1] / sqrt(dd)
            dx, dy, dz = dx * f, dy * f, dz * f
        else:
            dx, dy, dz = keep[i]
        ax, ay, az = ax + dx, ay + dy, az + dz
        out.append((ax, ay, az))
    return out


def _single(
    chain: _small.Chain, goal: _small.Vec, tol: float, max_iterations: int
) -> IKResult | None:
    """:func:`fabrik` of one chain, one target, no limits, no ``initial``, in Python floats:
    the batched steps for a batch of one (positions iterated, the rotations aimed once)."""
    S = _small
    local = list(chain.local)
    _, pos = chain.forward(local)
    if S.unfold_stuck(chain, pos, goal, tol):
        return None
    m = len(local) - 1
    gx, gy, gz = goal
    error = S.norm(S.sub(goal, pos[m]))
    done = error <= tol
    iterations = 0
    root = pos[0]
    to_goal = S.sub(goal, root)
    if max_iterations > 0 and not done and S.norm(to_goal) > chain.total:
        direction = _unit_s(to_goal)
        line = [root]
        acc = 0.0
        for k in range(1, m + 1):
            acc += chain.lengths[k]
            line.append(S.add(root, S.scale(direction, acc)))
        local, _ = _aim_chain_s(chain, local, line)
        _, pos = chain.forward(local)
        return S.chain_result(local, pos, S.norm(S.sub(goal, pos[m])), tol, 1)
    w = OMEGA
    sqrt = math.sqrt
    for _ in range(max_iterations):
        if done:
            break
        p = _iterate_p(chain, pos, goal)
        ex, ey, ez = p[m]
        ex, ey, ez = gx - ex, gy - ey, gz - ez
        new_error = sqrt(ex * ex + ey * ey + ez * ez)
        bold_at = [
            (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))
            for a, b in zip(pos, p, strict=True)
        ]
        keep = [(b[0] - a[0], b[1] - a[1], b[2] - a[2]) for a, b in pairwise(p)]
        pb = _restore_s(chain, bold_at, keep)
        ex, ey, ez = pb[m]
        ex, ey, ez = gx - ex, gy - ey, gz - ez
        bold_error = sqrt(ex * ex + ey * ey + ez * ez)
        if bold_error < new_error:
            p, new_error = pb, bold_error
        stalled = abs(error - new_error) <= 1e-6 * tol
        pos, error = p, new_error
        iterations += 1
        done = new_error <= tol or stalled
    if iterations:
        local, _ = _aim_chain_s(chain, local, pos)
    return S.chain_result(local, pos, error, tol, iterations)


def _unit_s(v: _small.Vec) -> _small.Vec:
    n = _small.norm(v)
    n = n if n > 0 else 1.0
    return (v[0] / n, v[1] / n, v[2] / n)
