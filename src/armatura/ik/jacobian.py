"""Jacobian damped least squares (DLS) for one chain or several goals at once.

Every solved joint has three rotation dofs, infinitesimal rotations about the model axes
through the joint; a joint limited to one axis (``hinge``, ``pivot``) keeps only that axis
(in model space, ``rotate(model_rotation, limit.axis)``) and a ``fixed`` joint none. The
effector velocity of dof ``a`` of joint ``s`` is ``a x (p_effector - p_s)``. Each iteration
solves ``(J J^T + lambda^2 I) y = e``, steps ``J^T y`` (joint steps clamped to
:data:`MAX_STEP` radians, the goal error to :data:`MAX_ERROR` of the chain length), projects
every solved joint onto its limit and halves the step of elements whose error grew. The
systems are ``(N, 3G, 3G)`` for G goals, solved by ``np.linalg.solve`` over the whole batch.
See ``docs/ik.md``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.ik import _small
from armatura.ik.ccd import descend, unfold
from armatura.ik.chain import (
    Joint,
    Linkage,
    Problem,
    forward,
    goal_error,
    prepare_chains,
    resolve_chain,
    result,
    single,
    take,
)
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

if TYPE_CHECKING:
    from armatura.ik.limits import Limits

__all__ = ["MAX_ERROR", "MAX_STEP", "dls"]

#: largest rotation (radians) of one joint in one step
MAX_STEP = 0.5
#: largest goal error fed to one step, as a fraction of the chain length
MAX_ERROR = 0.25


def _chains(
    skeleton: Skeleton, spec: Sequence[Joint] | Sequence[Sequence[Joint]]
) -> list[NDArray[np.intp]]:
    if isinstance(spec, str) or not isinstance(spec, Sequence) or len(spec) == 0:
        raise ValidationError(
            "chain_or_effectors: expected a chain (joint indices or names) or a sequence of "
            f"chains, got {spec!r}"
        )
    if all(isinstance(j, (int, str, np.integer)) for j in spec):
        return [resolve_chain(skeleton, spec)]  # type: ignore[arg-type]
    return [resolve_chain(skeleton, c) for c in spec]  # type: ignore[arg-type]


def _dof_axes(problem: Problem, rot: Float) -> Float:
    """``(N, S, 3, 3)`` projector onto each solved joint's allowed model-space rotation axes."""
    link, cons = problem.link, problem.constraint
    n, s_count = rot.shape[0], link.solved.size
    out = np.broadcast_to(np.eye(3), (n, s_count, 3, 3)).copy()
    for s, k in enumerate(link.solved):
        kind = cons.kinds[s]
        axis = cons.axes[s]
        if kind == "fixed":
            out[:, s] = 0.0
        elif kind in ("hinge", "pivot") and axis is not None:
            u = quat.rotate(rot[:, k], axis / np.linalg.norm(axis))
            out[:, s] = u[:, :, None] * u[:, None, :]
    return out


def _jacobian(
    link: Linkage, axes: Float, pos: Float, effectors: NDArray[np.intp], moves: NDArray[np.bool_]
) -> Float:
    """``(N, 3G, 3S)`` effector-position Jacobian of the allowed dofs."""
    n = pos.shape[0]
    g_count, s_count = effectors.size, link.solved.size
    jac = np.zeros((n, 3 * g_count, 3 * s_count))
    for s, k in enumerate(link.solved):
        for g, e in enumerate(effectors):
            if not moves[s, g]:
                continue
            r = pos[:, e] - pos[:, k]
            skew = np.zeros((n, 3, 3))  # a x r == -[r]x a
            skew[:, 0, 1], skew[:, 0, 2] = r[:, 2], -r[:, 1]
            skew[:, 1, 0], skew[:, 1, 2] = -r[:, 2], r[:, 0]
            skew[:, 2, 0], skew[:, 2, 1] = r[:, 1], -r[:, 0]
            jac[:, 3 * g : 3 * g + 3, 3 * s : 3 * s + 3] = skew @ axes[:, s]
    return jac


def _step(
    problem: Problem,
    sub: Linkage,
    q: Float,
    r: Float,
    p: Float,
    rows: NDArray[np.intp],
    effectors: NDArray[np.intp],
    moves: NDArray[np.bool_],
    lam: Float,
    scale: Float,
) -> Float:
    """Local rotations after one damped least-squares step of size ``scale (n,)``."""
    link = problem.link
    jac = _jacobian(link, _dof_axes(problem, r), p, effectors, moves)
    err = problem.target[rows] - p[:, effectors]  # (n, G, 3)
    size = np.linalg.norm(err, axis=-1, keepdims=True)
    cap = (MAX_ERROR * problem.link.total_length()[rows])[:, None, None]
    err = err * np.minimum(1.0, cap / np.where(size > 0, size, 1.0))
    g3 = jac.shape[1]
    system = jac @ np.swapaxes(jac, 1, 2) + (lam**2)[:, None, None] * np.eye(g3)
    y = np.linalg.solve(system, err.reshape(-1, g3, 1))
    dtheta = (np.swapaxes(jac, 1, 2) @ y).reshape(-1, link.solved.size, 3)
    angle = np.linalg.norm(dtheta, axis=-1, keepdims=True)
    dtheta *= np.minimum(1.0, MAX_STEP / np.where(angle > 0, angle, 1.0)) * scale[:, None, None]
    out = q.copy()
    for s, k in enumerate(link.solved):
        pk = link.parent[k]
        parent = sub.anchor_rotation[:, k] if pk < 0 else r[:, pk]
        turn = quat.from_rotvec(quat.rotate(quat.conjugate(parent), dtheta[:, s]))
        out[:, k] = quat.multiply(turn, q[:, k])
    out[:, link.solved] = problem.constraint.all(quat.normalize(out[:, link.solved]))
    return out


def dls(
    skeleton: Skeleton,
    pose: Pose,
    chain_or_effectors: Sequence[Joint] | Sequence[Sequence[Joint]],
    targets: ArrayLike,
    *,
    limits: Limits | None = None,
    damping: float = 0.1,
    tolerance: float | None = None,
    max_iterations: int = 100,
) -> IKResult:
    """Damped least squares IK for one chain or several chains with one goal each.

    ``chain_or_effectors`` is one chain (joint indices or names, root to effector) with
    ``targets (..., 3)``, or a sequence of G chains with ``targets (..., G, 3)`` (their joints
    may overlap, e.g. two arms from the same spine). The solved joints are every chain joint
    but the effectors' own, in increasing skeleton order; ``rotations_local`` holds them and
    ``positions`` every joint involved (the union of the chains, increasing order).
    ``damping`` is lambda as a fraction of the chain length (the sum of the bone lengths
    involved). ``error`` is the largest goal distance; ``reached`` needs all goals within
    ``tolerance`` (default 1e-4 of the chain length). Limits are projected after every step;
    single-chain elements left unreached with limits finish with up to ``max_iterations`` CCD
    sweeps (:func:`~armatura.ik.ccd.descend`), counted in ``iterations``. Solved frame by frame
    from the last frame's pose, a target moving round a circle in 500 steps changes no joint by
    more than 10x the target's angular step between frames (tested).
    """
    chains = _chains(skeleton, chain_or_effectors)
    if not np.isfinite(damping) or damping < 0:
        raise ValidationError(f"damping: expected a number >= 0, got {damping!r}")
    flat = isinstance(chain_or_effectors[0], (int, str, np.integer))
    goals = (
        None if len(chains) == 1 and (flat or not _is_nested(chain_or_effectors)) else len(chains)
    )
    if goals is None:
        one = single(skeleton, pose, chains[0], targets, limits, tolerance, max_iterations)
        if one is not None:
            fast = _single(*one, float(damping), int(max_iterations))
            if fast is not None:
                return fast
    problem = prepare_chains(
        skeleton, pose, chains, targets, goals, limits, tolerance, max_iterations
    )
    link = problem.link
    index = {int(j): k for k, j in enumerate(link.joints)}
    effectors = np.array([index[int(c[-1])] for c in chains], dtype=np.intp)
    moves = np.zeros((link.solved.size, effectors.size), dtype=bool)
    for g, e in enumerate(effectors):  # which solved joints are above which effector
        k = int(link.parent[e])
        while k >= 0:
            hit = np.flatnonzero(link.solved == k)
            moves[hit, g] = True
            k = int(link.parent[k])
    local = link.local.copy()
    if problem.constraint.active:
        local[:, link.solved] = problem.constraint.all(local[:, link.solved])
    if len(chains) == 1:
        local = unfold(link, local, problem.target[:, 0], problem.constraint, problem.tolerance)
    rot, pos = forward(link, local)
    error = goal_error(problem, pos, effectors)
    done = error <= problem.tolerance
    iterations = np.zeros(error.shape, dtype=np.int32)
    lam_all = damping * link.total_length()
    scale_all = np.ones(error.shape)
    for _ in range(max_iterations):
        rows = np.flatnonzero(~done)
        if rows.size == 0:
            break
        sub = take(link, rows)
        q = _step(
            problem,
            sub,
            local[rows],
            rot[rows],
            pos[rows],
            rows,
            effectors,
            moves,
            lam_all[rows],
            scale_all[rows],
        )
        r, p = forward(sub, q)
        new_error = goal_error(problem, p, effectors, rows)
        worse = new_error > error[rows]
        keep = ~worse
        # accept improving steps; halve the step of the others and retry next iteration
        scale_all[rows] = np.where(
            worse, scale_all[rows] * 0.5, np.minimum(1.0, scale_all[rows] * 2.0)
        )
        stalled = keep & (error[rows] - new_error <= 1e-6 * problem.tolerance[rows])
        upd = rows[keep]
        local[upd], rot[upd], pos[upd] = q[keep], r[keep], p[keep]
        error[upd] = new_error[keep]
        iterations[rows] += 1
        done[rows] = (error[rows] <= problem.tolerance[rows]) | (scale_all[rows] < 1e-6) | stalled
    if problem.constraint.active and len(chains) == 1:  # stuck on a limit: finish by descent
        descend(problem, local, pos, error, iterations, error > problem.tolerance, max_iterations)
    return result(problem, local, pos, error, iterations)


def _is_nested(spec: object) -> bool:
    return isinstance(spec, Sequence) and not all(
        isinstance(j, (int, str, np.integer)) for j in spec
    )


def _solve3(a: tuple[float, ...], b: _small.Vec) -> _small.Vec:
    """``A x = b`` for the symmetric 3 x 3 ``A = (a00, a11, a22, a01, a02, a12)`` (positive
    definite here: ``J J^T + lambda^2 I``), by Cramer's rule."""
    a00, a11, a22, a01, a02, a12 = a
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    b0, b1, b2 = b
    return (
        (c00 * b0 + c01 * b1 + c02 * b2) / det,
        (c01 * b0 + c11 * b1 + c12 * b2) / det,
        (c02 * b0 + c12 * b1 + c22 * b2) / det,
    )


def _single(
    chain: _small.Chain, goal: _small.Vec, tol: float, damping: float, max_iterations: int
) -> IKResult | None:
    """:func:`dls` of one chain, one target, no limits, in Python floats: the batched steps
    for a batch of one (``J J^T = sum_s |r_s|^2 I - r_s r_s^T`` and ``J^T y = r_s x y`` for
    the free joints written out; the 3 x 3 system by Cramer's rule)."""
    S = _small
    local = list(chain.local)
    rot, pos = chain.forward(local)
    if S.unfold_stuck(chain, pos, goal, tol):
        return None
    m = len(local) - 1
    error = S.norm(S.sub(goal, pos[m]))
    iterations = 0
    lam2 = (damping * chain.total) ** 2
    cap = MAX_ERROR * chain.total
    step_scale = 1.0
    sqrt, sin, cos, max_step = math.sqrt, math.sin, math.cos, MAX_STEP
    done = error <= tol
    for _ in range(max_iterations):
        if done:
            break
        end = pos[m]
        err = S.sub(goal, end)
        size = S.norm(err)
        f = min(1.0, cap / (size if size > 0 else 1.0))
        err = (err[0] * f, err[1] * f, err[2] * f)
        xx = yy = zz = xy = xz = yz = 0.0
        arms = []
        ex, ey, ez = end
        for s in range(m):
            ps = pos[s]
            rx, ry, rz = ex - ps[0], ey - ps[1], ez - ps[2]
            arms.append((rx, ry, rz))
            xx += ry * ry + rz * rz
            yy += rx * rx + rz * rz
            zz += rx * rx + ry * ry
            xy -= rx * ry
            xz -= rx * rz
            yz -= ry * rz
        y0, y1, y2 = _solve3((xx + lam2, yy + lam2, zz + lam2, xy, xz, yz), err)
        q = list(local)
        px, py, pz, pw = chain.anchor
        # the new chain's forward kinematics, joint by joint as the rotations are made
        cx, cy, cz, cw = px, py, pz, pw
        at = chain.root
        r_new, p_new = [], [at]
        offsets = chain.offsets
        pi_ = math.pi
        for s in range(m):
            rx, ry, rz = arms[s]
            dx, dy, dz = ry * y2 - rz * y1, rz * y0 - rx * y2, rx * y1 - ry * y0
            angle = sqrt(dx * dx + dy * dy + dz * dz)
            # min(1, MAX_STEP / angle) (1 for angle 0), without the call
            f = (max_step / angle if angle > max_step else 1.0) * step_scale
            dx, dy, dz = dx * f, dy * f, dz * f
            # the step in the parent's frame: rotate by conj(parent)
            tx = 2.0 * (-py * dz + pz * dy)
            ty = 2.0 * (-pz * dx + px * dz)
            tz = 2.0 * (-px * dy + py * dx)
            vx = dx + pw * tx + (-py * tz + pz * ty)
            vy = dy + pw * ty + (-pz * tx + px * tz)
            vz = dz + pw * tz + (-px * ty + py * tx)
            # from_rotvec: exp(v / 2) with numpy's sinc
            hx, hy, hz = vx * 0.5, vy * 0.5, vz * 0.5
            theta = sqrt(hx * hx + hy * hy + hz * hz)
            if theta == 0.0:
                sinc = 1.0
            else:
                arg = pi_ * (theta / pi_)
                sinc = sin(arg) / arg
            ax, ay, az, aw = hx * sinc, hy * sinc, hz * sinc, cos(theta)
            bx, by, bz, bw = local[s]
            ox = aw * bx + ax * bw + ay * bz - az * by
            oy = aw * by - ax * bz + ay * bw + az * bx
            oz = aw * bz + ax * by - ay * bx + az * bw
            ow = aw * bw - ax * bx - ay * by - az * bz
            n = sqrt(ox * ox + oy * oy + oz * oz + ow * ow)
            bx, by, bz, bw = ox / n, oy / n, oz / n, ow / n
            q[s] = (bx, by, bz, bw)
            px, py, pz, pw = rot[s]
            cx, cy, cz, cw = (
                cw * bx + cx * bw + cy * bz - cz * by,
                cw * by - cx * bz + cy * bw + cz * bx,
                cw * bz + cx * by - cy * bx + cz * bw,
                cw * bw - cx * bx - cy * by - cz * bz,
            )
            r_new.append((cx, cy, cz, cw))
            ox, oy, oz = offsets[s + 1]
            tx = 2.0 * (cy * oz - cz * oy)
            ty = 2.0 * (cz * ox - cx * oz)
            tz = 2.0 * (cx * oy - cy * ox)
            at = (
                at[0] + (ox + cw * tx + (cy * tz - cz * ty)),
                at[1] + (oy + cw * ty + (cz * tx - cx * tz)),
                at[2] + (oz + cw * tz + (cx * ty - cy * tx)),
            )
            p_new.append(at)
        r_new.append(S.qmul((cx, cy, cz, cw), local[m]))
        new_error = S.norm(S.sub(goal, p_new[m]))
        worse = new_error > error
        step_scale = step_scale * 0.5 if worse else min(1.0, step_scale * 2.0)
        stalled = not worse and error - new_error <= 1e-6 * tol
        if not worse:
            local, rot, pos, error = q, r_new, p_new, new_error
        iterations += 1
        done = error <= tol or step_scale < 1e-6 or stalled
    return S.chain_result(local, pos, error, tol, iterations)
