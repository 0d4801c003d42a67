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
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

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
    """One backward + forward pass on rows ``sub``; returns the new local rotations."""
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
        if i < m - 1 and cons.active:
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
    positions. A target farther than the chain length from the root is unreachable: without
    limits the chain is stretched straight toward it in one pass (``reached`` False); with
    limits the passes run until the error stops improving. Elements stop when reached, or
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


def _aimed_positions(chain: _small.Chain, positions: list[_small.Vec]) -> list[_small.Vec] | None:
    """The chain positions after :func:`_aim_chain_s` at ``positions``: from the root, each
    bone along ``positions[i + 1] - positions[i]`` at its own length (None where one of those
    vanishes: then the aim keeps the bone as it was)."""
    at = chain.root
    out = [at]
    lengths = chain.lengths
    for i in range(len(positions) - 1):
        a, b = positions[i], positions[i + 1]
        dx, dy, dz = b[0] - a[0], b[1] - a[1], b[2] - a[2]
        n2 = dx * dx + dy * dy + dz * dz
        if n2 <= 1e-300:
            return None
        f = lengths[i + 1] / math.sqrt(n2)
        at = (at[0] + dx * f, at[1] + dy * f, at[2] + dz * f)
        out.append(at)
    return out


def _iterate_s(
    chain: _small.Chain,
    q: list[_small.Quat],
    r: list[_small.Quat],
    p: list[_small.Vec],
    goal: _small.Vec,
) -> tuple[list[_small.Quat], list[_small.Quat], list[_small.Vec]]:
    """:func:`_iterate` of one chain without limits, normalized as :func:`fabrik` does; and
    the model rotations and positions of the result.

    The forward pass works in model space: with ``b`` the bone placed by the backward pass,
    ``parent * aim(conj(parent) * model, offset, conj(parent) * d) ==
    rotation_between(b, d) * model`` (a rotation of both vectors turns the shortest arc
    alike), so each joint costs one shortest arc and the joint's new frame is the model
    rotation the forward kinematics would give (to rounding)."""
    S = _small
    m = len(q) - 1
    off = chain.offsets
    lengths = chain.lengths
    new = list(p)
    model = list(r)
    back: list[_small.Vec] = [(0.0, 0.0, 0.0)] * m
    new[m] = goal
    turn_by, sqrt = S.turn_by, math.sqrt
    for i in range(m - 1, -1, -1):
        # the bone as posed is p[i + 1] - p[i] (r and p are one forward kinematics); the
        # shortest arc (S.turn_by, written out) turns it onto d, where it lies at its length
        target = new[i + 1]
        pi, pn = p[i], p[i + 1]
        dx, dy, dz = target[0] - pi[0], target[1] - pi[1], target[2] - pi[2]
        ux, uy, uz = pn[0] - pi[0], pn[1] - pi[1], pn[2] - pi[2]
        nu2 = ux * ux + uy * uy + uz * uz
        dd = dx * dx + dy * dy + dz * dz
        mi = None
        if nu2 > 1e-300 and dd > 1e-300:
            nu, nd = sqrt(nu2), sqrt(dd)
            ax, ay, az = ux / nu, uy / nu, uz / nu
            bx, by, bz = dx / nd, dy / nd, dz / nd
            c = ax * bx + ay * by + az * bz
            wx, wy, wz = bx - c * ax, by - c * ay, bz - c * az
            x, y, z = ay * wz - az * wy, az * wx - ax * wz, ax * wy - ay * wx
            w = (x * x + y * y + z * z) / (1.0 + abs(c)) if c < 0 else 1.0 + c
            if w >= 1e-200:
                n = sqrt(x * x + y * y + z * z + w * w)
                x, y, z, w = x / n, y / n, z / n, w / n
                qx, qy, qz, qw = model[i]
                mi = (
                    w * qx + x * qw + y * qz - z * qy,
                    w * qy - x * qz + y * qw + z * qx,
                    w * qz + x * qy - y * qx + z * qw,
                    w * qw - x * qx - y * qy - z * qz,
                )
        if mi is None:
            mi = turn_by((ux, uy, uz), (dx, dy, dz), model[i])
        model[i] = mi
        if dd > 1e-300:
            f = lengths[i + 1] / sqrt(dd)
            bx, by, bz = dx * f, dy * f, dz * f
        else:
            bx, by, bz = S.qrot(mi, off[i + 1])
        back[i] = (bx, by, bz)
        new[i] = (target[0] - bx, target[1] - by, target[2] - bz)
    out = list(q)
    rot = list(r)
    pos = list(p)
    px, py, pz, pw = chain.anchor
    at = p[0]
    for i in range(m):
        nxt = new[i + 1]
        dx, dy, dz = nxt[0] - at[0], nxt[1] - at[1], nxt[2] - at[2]
        ux, uy, uz = back[i]
        nu2 = ux * ux + uy * uy + uz * uz
        dd = dx * dx + dy * dy + dz * dz
        frame = None
        if nu2 > 1e-300 and dd > 1e-300:
            nu, nd = sqrt(nu2), sqrt(dd)
            ax, ay, az = ux / nu, uy / nu, uz / nu
            bx, by, bz = dx / nd, dy / nd, dz / nd
            c = ax * bx + ay * by + az * bz
            wx, wy, wz = bx - c * ax, by - c * ay, bz - c * az
            x, y, z = ay * wz - az * wy, az * wx - ax * wz, ax * wy - ay * wx
            w = (x * x + y * y + z * z) / (1.0 + abs(c)) if c < 0 else 1.0 + c
            if w >= 1e-200:
                n = sqrt(x * x + y * y + z * z + w * w)
                x, y, z, w = x / n, y / n, z / n, w / n
                qx, qy, qz, qw = model[i]
                frame = (
                    w * qx + x * qw + y * qz - z * qy,
                    w * qy - x * qz + y * qw + z * qx,
                    w * qz + x * qy - y * qx + z * qw,
                    w * qw - x * qx - y * qy - z * qz,
                )
        if frame is None:
            frame = turn_by((ux, uy, uz), (dx, dy, dz), model[i])
        # conj(parent) * frame
        bx, by, bz, bw = frame
        x = pw * bx - px * bw - py * bz + pz * by
        y = pw * by + px * bz - py * bw - pz * bx
        z = pw * bz - px * by + py * bx - pz * bw
        w = pw * bw + px * bx + py * by + pz * bz
        qi = q[i]
        if x * qi[0] + y * qi[1] + z * qi[2] + w * qi[3] < 0:
            x, y, z, w = -x, -y, -z, -w
        n = sqrt(x * x + y * y + z * z + w * w)
        out[i] = (x / n, y / n, z / n, w / n)
        px, py, pz, pw = frame
        rot[i] = frame
        if dd > 1e-300:
            f = lengths[i + 1] / sqrt(dd)
            at = (at[0] + dx * f, at[1] + dy * f, at[2] + dz * f)
        else:
            at = S.add(at, S.qrot(frame, off[i + 1]))
        pos[i + 1] = at
    parent = (px, py, pz, pw)
    rot[m] = S.qmul(parent, q[m])
    return out, rot, pos


def _single(
    chain: _small.Chain, goal: _small.Vec, tol: float, max_iterations: int
) -> IKResult | None:
    """:func:`fabrik` of one chain, one target, no limits, no ``initial``, in Python floats:
    the batched steps for a batch of one. The over-relaxed step is judged by its positions
    alone (each bone along the displaced joints); its rotations are built only when it wins."""
    S = _small
    local = list(chain.local)
    rot, pos = chain.forward(local)
    if S.unfold_stuck(chain, pos, goal, tol):
        return None
    m = len(local) - 1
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
        rot, pos = chain.forward(local)
        error = S.norm(S.sub(goal, pos[m]))
        iterations, done = 1, True
    w = OMEGA
    for _ in range(max_iterations):
        if done:
            break
        q, r, p = _iterate_s(chain, local, rot, pos, goal)
        new_error = S.norm(S.sub(goal, p[m]))
        bold_at = [
            (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]))
            for a, b in zip(pos, p, strict=True)
        ]
        pb = _aimed_positions(chain, bold_at)
        if pb is None:
            bold, rb = _aim_chain_s(chain, q, bold_at)
            rb, pb = chain.forward(bold)
            if S.norm(S.sub(goal, pb[m])) < new_error:
                q, r, p, new_error = bold, rb, pb, S.norm(S.sub(goal, pb[m]))
        else:
            bold_error = S.norm(S.sub(goal, pb[m]))
            if bold_error < new_error:
                q, r = _aim_chain_s(chain, q, bold_at)
                p, new_error = pb, bold_error
        stalled = abs(error - new_error) <= 1e-6 * tol
        local, rot, pos, error = q, r, p, new_error
        iterations += 1
        done = new_error <= tol or stalled
    return S.chain_result(local, pos, error, tol, iterations)


def _unit_s(v: _small.Vec) -> _small.Vec:
    n = _small.norm(v)
    n = n if n > 0 else 1.0
    return (v[0] / n, v[1] / n, v[2] / n)
