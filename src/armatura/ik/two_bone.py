"""Analytic two-bone IK (arms, legs): law of cosines in a bend plane, vectorized over targets.

See ``docs/ik.md`` ("Two-bone"). The chain is ``(upper, lower, end)``: ``lower`` a descendant of
``upper`` and ``end`` of ``lower`` (joints in between keep their local rotations). Only the
local rotations of ``upper`` and ``lower`` change.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, broadcast, finite
from armatura.errors import ValidationError
from armatura.ik import _small as S
from armatura.ik.limits import Limits, project
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.fk import chain_to_model, model_rotations

__all__ = ["soft_distance", "two_bone"]

_EPS = 1e-12


def _norm(v: Float) -> Float:
    return np.sqrt(np.einsum("...i,...i->...", v, v))


def _dot(a: Float, b: Float) -> Float:
    return np.einsum("...i,...i->...", a, b)


def _unit_or(
    v: Float, fallback: Float, scale: Float | float = 1.0
) -> tuple[Float, NDArray[np.bool_]]:
    """``v / |v|`` where ``|v| > 1e-9 * scale``, else ``fallback``; and the mask of fallbacks."""
    n = _norm(v)
    bad = n <= 1e-9 * np.asarray(scale)
    safe = np.where(bad, 1.0, n)[..., None]
    return np.where(bad[..., None], fallback, v / safe), bad


def _perpendicular(u: Float) -> Float:
    """A unit vector perpendicular to each unit ``u``: ``u x e``, ``e`` the least aligned axis."""
    e = np.eye(3)[np.argmin(np.abs(u), axis=-1)]
    p = np.cross(u, e)
    return p / _norm(p)[..., None]


def _reject(v: Float, u: Float) -> Float:
    """The part of ``v`` perpendicular to unit ``u``."""
    return v - _dot(v, u)[..., None] * u


def _frame(x: Float, y: Float) -> Float:
    """Rotation matrices with columns ``(x, y, x cross y)`` (``x``, ``y`` orthonormal)."""
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def soft_distance(distance: ArrayLike, reach: ArrayLike, soft: float) -> Float:
    """The soft-IK effective distance: ``d`` below ``h = reach - s``, ``s = soft * reach``, and
    ``h + s (1 - exp(-(d - h) / s))`` above, so it approaches ``reach`` smoothly (C1 at ``h``)."""
    d = np.asarray(distance, dtype=np.float64)
    length = np.asarray(reach, dtype=np.float64)
    if soft <= 0.0:
        return np.minimum(d, length)
    s = soft * length
    h = length - s
    return np.where(d > h, h + s * (1.0 - np.exp(-(d - h) / s)), d)


class _Chain(NamedTuple):
    """The chain as posed, broadcast to the batch: model positions of the three joints, the
    model rotations of ``upper``, of ``upper``'s parent and of ``lower``'s parent, ``lower``'s
    local rotation, the two bones and their lengths."""

    a: Float
    b: Float
    c: Float
    upper_model: Float
    parent_upper: Float
    parent_lower: Float
    lower_local: Float
    ab: Float
    bc: Float
    len_a: Float
    len_b: Float


def _check(
    skeleton: Skeleton,
    pose: Pose,
    chain: Sequence[int | str],
    target: ArrayLike,
    pole: ArrayLike | None,
    swivel: ArrayLike | None,
    soft: float,
) -> tuple[tuple[int, int, int], Float, Float | None, Float | None, tuple[int, ...]]:
    """Validate the arguments: the joints, target, pole, swivel and their batch shape."""
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    if len(chain) != 3:
        raise ValidationError(f"chain: expected (upper, lower, end), got {len(chain)} joints")
    ju, jl, je = (skeleton.resolve(j) for j in chain)
    skeleton.chain(ju, jl)
    skeleton.chain(jl, je)
    if ju == jl or jl == je:
        raise ValidationError(f"chain: expected three different joints, got {tuple(chain)}")
    if not 0.0 <= soft < 1.0:
        raise ValidationError(f"soft: expected a number in [0, 1), got {soft}")
    if target is None:
        raise ValidationError("target: expected a point (..., 3), got None")
    t = finite(target, "target", (3,))
    p = None if pole is None else finite(pole, "pole", (3,))
    sw = None if swivel is None else np.asarray(swivel, dtype=np.float64)
    if sw is not None and not np.all(np.isfinite(sw)):
        raise ValidationError("swivel: expected finite numbers, got NaN or inf")
    if (
        pose.translation.ndim == 2
        and t.ndim == 1
        and (p is None or p.ndim == 1)
        and (sw is None or sw.ndim == 0)
    ):
        return (ju, jl, je), t, p, sw, ()  # one pose, one target: nothing to broadcast
    batch = broadcast(
        "two_bone", np.empty(pose.shape), t[..., 0], *(() if p is None else (p[..., 0],)),
        *(() if sw is None else (sw,)),
    )  # fmt: skip
    return (ju, jl, je), t, p, sw, batch


def _measure(
    skeleton: Skeleton, pose: Pose, joints: tuple[int, int, int], batch: tuple[int, ...]
) -> _Chain:
    """The chain as posed (forward kinematics); zero-length bones are a ValidationError."""
    ju, jl, je = joints
    model = local_to_model(skeleton, pose)[..., :3, 3]
    a_pos, b_pos, c_pos = (np.broadcast_to(model[..., j, :], (*batch, 3)) for j in joints)
    rotations = model_rotations(skeleton, pose.rotation)
    pu, pl = int(skeleton.parents[ju]), int(skeleton.parents[jl])
    parent_upper = rotations[..., pu, :] if pu >= 0 else quat.identity(pose.shape)
    ab, bc = b_pos - a_pos, c_pos - b_pos
    len_a, len_b = _norm(ab), _norm(bc)
    if np.any(len_a <= _EPS) or np.any(len_b <= _EPS):
        which = "upper-lower" if np.any(len_a <= _EPS) else "lower-end"
        raise ValidationError(
            f"two_bone: expected bones of non-zero length, got a zero-length {which} bone "
            f"({skeleton.names[ju]!r}, {skeleton.names[jl]!r}, {skeleton.names[je]!r})"
        )
    return _Chain(
        a_pos, b_pos, c_pos,
        np.broadcast_to(rotations[..., ju, :], (*batch, 4)),
        np.broadcast_to(parent_upper, (*batch, 4)),
        np.broadcast_to(rotations[..., pl, :], (*batch, 4)),
        np.broadcast_to(pose.rotation[..., jl, :], (*batch, 4)),
        ab, bc, len_a, len_b,
    )  # fmt: skip


def _bend_plane(
    ch: _Chain, t: Float, pole: Float | None, swivel: Float | None
) -> tuple[Float, Float, Float, Float]:
    """The unit direction ``u`` from the root to the target, its distance, the unit ``v``
    across it on the side the middle joint bends to (the current side carried along by the
    shortest arc, or toward ``pole``, turned by ``swivel``), and the current knee side."""
    reach = ch.len_a + ch.len_b
    ab_u = ch.ab / ch.len_a[..., None]
    # direction to the target, with fallbacks for a target at the root
    to_target = t - ch.a
    dist = _norm(to_target)
    current_dir, _ = _unit_or(ch.c - ch.a, ab_u, reach)
    u, _ = _unit_or(to_target, current_dir, reach)
    # knee side of the current pose, carried by the shortest arc from (C - A) to the target
    ref_side = _perpendicular(u)
    knee_now, _ = _unit_or(_reject(ch.ab, current_dir), ref_side, reach)
    carried = quat.rotate(quat.from_two_vectors(current_dir, u), knee_now)
    v, _ = _unit_or(_reject(carried, u), ref_side)
    if pole is not None:
        v, _ = _unit_or(_reject(pole - ch.a, u), v, reach)  # pole on the axis: keep the plane
    if swivel is not None:
        v = quat.rotate(quat.from_axis_angle(u, swivel), v)
    return u, v, dist, knee_now


def _triangle(ch: _Chain, dist: Float, soft: float) -> tuple[Float, Float, Float]:
    """The target triangle by the law of cosines: the effective distance, the angle at the
    root and the interior angle at the middle joint (from ``1 - cos`` written as products,
    stable near full extension and full fold)."""
    len_a, len_b = ch.len_a, ch.len_b
    reach = len_a + len_b
    d_eff = np.clip(soft_distance(dist, reach, soft), np.abs(len_a - len_b), reach)
    long_gap = len_a + len_b - d_eff
    one_minus_cos_root = (len_b - len_a + d_eff) * long_gap / np.maximum(2.0 * len_a * d_eff, _EPS)
    root_angle = 2.0 * np.arcsin(np.sqrt(np.clip(0.5 * one_minus_cos_root, 0.0, 1.0)))
    root_angle = np.where(d_eff > _EPS, root_angle, 0.0)
    one_plus_cos_int = long_gap * (len_a + len_b + d_eff) / (2.0 * len_a * len_b)
    interior = np.pi - 2.0 * np.arcsin(np.sqrt(np.clip(0.5 * one_plus_cos_int, 0.0, 1.0)))
    return d_eff, root_angle, interior


def _rotations(
    ch: _Chain,
    pole: Float | None,
    u: Float,
    v: Float,
    knee_now: Float,
    root_angle: Float,
    interior: Float,
) -> Float:
    """The new local rotations ``(..., 2, 4)`` of upper and lower: 1) bend the lower joint
    about the current bend normal to the target interior angle, 2) rotate the whole chain
    about the root, ``(AB, normal) -> (B' - A, v x u)``."""
    ab_u = ch.ab / ch.len_a[..., None]
    reach = ch.len_a + ch.len_b
    b_dir = np.cos(root_angle)[..., None] * u + np.sin(root_angle)[..., None] * v
    normal_pref = np.cross(_reject(knee_now, ab_u), ab_u)  # for a straight chain: knee -> v side
    if pole is not None:
        normal_pref = np.cross(_reject(pole - ch.a, ab_u), ab_u)
    normal_fallback, _ = _unit_or(normal_pref, _perpendicular(ab_u), reach)
    normal, _ = _unit_or(np.cross(ch.ab, ch.bc), normal_fallback, ch.len_a * ch.len_b)
    interior_now = np.arctan2(_norm(np.cross(-ch.ab, ch.bc)), _dot(-ch.ab, ch.bc))
    bend = quat.from_axis_angle(normal, interior_now - interior)
    target_normal = np.cross(v, u)
    rot = np.einsum("...ij,...kj->...ik", _frame(b_dir, target_normal), _frame(ab_u, normal))
    swing = quat.from_matrix(rot)
    new_upper_model = quat.multiply(swing, ch.upper_model)
    upper_local = quat.multiply(quat.conjugate(ch.parent_upper), new_upper_model)
    parent_lower = ch.parent_lower
    lower_model = quat.multiply(bend, quat.multiply(parent_lower, ch.lower_local))
    lower_local = quat.multiply(quat.conjugate(parent_lower), lower_model)
    return np.stack([upper_local, lower_local], axis=-2)


def _positions(ch: _Chain, rotations: Float) -> Float:
    """Model positions ``(..., 3, 3)`` of the three joints from the final local rotations (the
    limits may have changed them): forward kinematics of the chain below upper's parent, the
    joints between upper and lower held as they are."""
    upper_to_lower_parent = quat.multiply(quat.conjugate(ch.upper_model), ch.parent_lower)
    lower_model_old = quat.multiply(ch.parent_lower, ch.lower_local)
    offsets = np.stack([
        np.zeros_like(ch.ab),
        quat.rotate(quat.conjugate(ch.upper_model), ch.ab),
        quat.rotate(quat.conjugate(lower_model_old), ch.bc),
    ], axis=-2)  # fmt: skip
    local = np.stack([
        rotations[..., 0, :],
        quat.multiply(upper_to_lower_parent, rotations[..., 1, :]),
        quat.identity(ch.len_a.shape),
    ], axis=-2)  # fmt: skip
    _, positions = chain_to_model(
        [-1, 0, 1],
        local,
        offsets,
        root_rotation=ch.parent_upper[..., None, :],
        root_position=ch.a[..., None, :],
    )
    return positions


def two_bone(
    skeleton: Skeleton,
    pose: Pose,
    chain: Sequence[int | str],
    target: ArrayLike,
    *,
    pole: ArrayLike | None = None,
    swivel: ArrayLike | None = None,
    soft: float = 0.0,
    limits: Limits | None = None,
    tolerance: float | None = None,
) -> IKResult:
    """Solve ``chain = (upper, lower, end)`` so that ``end`` reaches ``target (..., 3)``.

    ``pose`` (any batch shape) is the initial pose; ``target``, ``pole`` (model-space point the
    middle joint bends towards) and ``swivel`` (radians about the root-target axis, added to the
    chosen bend plane) broadcast against its batch. Without ``pole`` the current bend plane is
    kept. ``soft`` in ``[0, 1)`` eases the reach near full extension (:func:`soft_distance`).
    ``limits``: 2 entries (upper, lower) or one per skeleton joint, projected with the rest
    rotations. ``tolerance`` defaults to ``1e-6 * (upper + lower length)``.

    Steps: validate; measure the chain as posed; the bend plane (direction to the target,
    the side the middle joint bends to); the target triangle (law of cosines); the new local
    rotations (bend, then swing about the root), limited; the positions they give.
    """
    joints, t, p, sw, batch = _check(skeleton, pose, chain, target, pole, swivel, soft)
    if (
        batch == ()
        and limits is None
        and t.ndim == 1
        and (p is None or p.ndim == 1)
        and (sw is None or sw.ndim == 0)
    ):
        one = _single(skeleton, pose, joints, t, p, sw, soft, tolerance)
        if one is not None:
            return one
    ch = _measure(skeleton, pose, joints, batch)
    u, v, dist, knee_now = _bend_plane(ch, t, p, sw)
    _, root_angle, interior = _triangle(ch, dist, soft)
    rotations = _rotations(ch, p, u, v, knee_now, root_angle, interior)
    if limits is not None:
        rotations = _apply_limits(skeleton, rotations, limits, joints[:2])
    positions = _positions(ch, rotations)
    error = _norm(positions[..., 2, :] - t)
    reach = ch.len_a + ch.len_b
    tol = 1e-6 * reach if tolerance is None else np.asarray(tolerance, dtype=np.float64)
    return IKResult(
        rotations_local=rotations,
        positions=positions,
        reached=error <= tol,
        error=error,
        iterations=np.zeros(batch, dtype=np.int32),
    )


def _apply_limits(
    skeleton: Skeleton, rotations: Float, limits: Limits, joints: tuple[int, int]
) -> Float:
    if not isinstance(limits, Limits):
        raise ValidationError(f"limits: expected a Limits, got {type(limits).__name__}")
    if len(limits) == len(skeleton) and len(skeleton) != 2:
        limits = limits.select(joints)
    if len(limits) != 2:
        raise ValidationError(
            f"limits: expected 2 entries (upper, lower) or {len(skeleton)} (one per joint), "
            f"got {len(limits)}"
        )
    rest = skeleton.rest.rotation[list(joints)]
    return project(rotations, limits, rest=rest)


def _unit_or_s(v: S.Vec, fallback: S.Vec, scale: float = 1.0) -> S.Vec:
    n = S.norm(v)
    if n <= 1e-9 * scale:
        return fallback
    return (v[0] / n, v[1] / n, v[2] / n)


def _reject_s(v: S.Vec, u: S.Vec) -> S.Vec:
    d = S.dot(v, u)
    return (v[0] - d * u[0], v[1] - d * u[1], v[2] - d * u[2])


def _single(
    skeleton: Skeleton,
    pose: Pose,
    joints: tuple[int, int, int],
    t: Float,
    pole: Float | None,
    swivel: Float | None,
    soft: float,
    tolerance: float | None,
) -> IKResult | None:
    """The solve of one target on one pose, in Python floats (:mod:`armatura.ik._small`): the
    steps of the batched path, operation for operation. None where it does not apply (a pose
    with non-unit scales on the chain's path: the batched path handles those)."""
    ju, jl, je = joints
    if pose.joint_count != len(skeleton):
        return None  # the batched path raises that error
    path = [je, *skeleton.ancestors(je)][::-1]
    if not (pose.scale[path] == 1.0).all():
        return None
    rows = pose.rotation[path].tolist()
    offsets = pose.translation[path].tolist()
    parents = skeleton.parents
    model_rot: dict[int, S.Quat] = {}
    model_pos: dict[int, S.Vec] = {}
    for j, r, o in zip(path, rows, offsets, strict=True):
        pj = int(parents[j])
        q = (r[0], r[1], r[2], r[3])
        if pj < 0:
            model_rot[j], model_pos[j] = q, (o[0], o[1], o[2])
        else:
            model_rot[j] = S.qmul(model_rot[pj], q)
            model_pos[j] = S.add(model_pos[pj], S.qrot(model_rot[pj], (o[0], o[1], o[2])))
    a, b, c = model_pos[ju], model_pos[jl], model_pos[je]
    pu, pl = int(parents[ju]), int(parents[jl])
    upper_model = model_rot[ju]
    parent_upper = model_rot[pu] if pu >= 0 else S.IDENTITY
    parent_lower = model_rot[pl]
    r = rows[path.index(jl)]
    lower_local = (r[0], r[1], r[2], r[3])
    ab, bc = S.sub(b, a), S.sub(c, b)
    len_a, len_b = S.norm(ab), S.norm(bc)
    if len_a <= _EPS or len_b <= _EPS:
        return None  # the batched path raises the error
    target = (float(t[0]), float(t[1]), float(t[2]))
    pole_s = None if pole is None else (float(pole[0]), float(pole[1]), float(pole[2]))
    # bend plane
    reach = len_a + len_b
    ab_u = (ab[0] / len_a, ab[1] / len_a, ab[2] / len_a)
    to_target = S.sub(target, a)
    dist = S.norm(to_target)
    current_dir = _unit_or_s(S.sub(c, a), ab_u, reach)
    u = _unit_or_s(to_target, current_dir, reach)
    ref_side = S.least_axis_perpendicular(u)
    knee_now = _unit_or_s(_reject_s(ab, current_dir), ref_side, reach)
    carried = S.qrot(S.from_two_vectors(current_dir, u), knee_now)
    v = _unit_or_s(_reject_s(carried, u), ref_side)
    if pole_s is not None:
        v = _unit_or_s(_reject_s(S.sub(pole_s, a), u), v, reach)
    if swivel is not None:
        v = S.qrot(S.from_axis_angle(u, float(swivel)), v)
    # triangle
    if soft <= 0.0:
        d_soft = min(dist, reach)
    else:
        s_len = soft * reach
        h = reach - s_len
        d_soft = h + s_len * (1.0 - math.exp(-(dist - h) / s_len)) if dist > h else dist
    d_eff = min(max(d_soft, abs(len_a - len_b)), reach)
    long_gap = len_a + len_b - d_eff
    one_minus_cos_root = (len_b - len_a + d_eff) * long_gap / max(2.0 * len_a * d_eff, _EPS)
    root_angle = 2.0 * math.asin(math.sqrt(min(max(0.5 * one_minus_cos_root, 0.0), 1.0)))
    if not d_eff > _EPS:
        root_angle = 0.0
    one_plus_cos_int = long_gap * (len_a + len_b + d_eff) / (2.0 * len_a * len_b)
    interior = math.pi - 2.0 * math.asin(math.sqrt(min(max(0.5 * one_plus_cos_int, 0.0), 1.0)))
    # rotations
    cr, sr = math.cos(root_angle), math.sin(root_angle)
    b_dir = (cr * u[0] + sr * v[0], cr * u[1] + sr * v[1], cr * u[2] + sr * v[2])
    if pole_s is not None:
        normal_pref = S.cross(_reject_s(S.sub(pole_s, a), ab_u), ab_u)
    else:
        normal_pref = S.cross(_reject_s(knee_now, ab_u), ab_u)
    normal_fallback = _unit_or_s(normal_pref, S.least_axis_perpendicular(ab_u), reach)
    normal = _unit_or_s(S.cross(ab, bc), normal_fallback, len_a * len_b)
    minus_ab = (-ab[0], -ab[1], -ab[2])
    interior_now = math.atan2(S.norm(S.cross(minus_ab, bc)), S.dot(minus_ab, bc))
    bend = S.from_axis_angle(normal, interior_now - interior)
    target_normal = S.cross(v, u)
    z1, z2 = S.cross(b_dir, target_normal), S.cross(ab_u, normal)
    bx, by, bz = b_dir
    tx, ty, tz = target_normal
    ux_, uy_, uz_ = ab_u
    nx, ny, nz = normal
    m = (
        (bx * ux_ + tx * nx + z1[0] * z2[0], bx * uy_ + tx * ny + z1[0] * z2[1],
         bx * uz_ + tx * nz + z1[0] * z2[2]),
        (by * ux_ + ty * nx + z1[1] * z2[0], by * uy_ + ty * ny + z1[1] * z2[1],
         by * uz_ + ty * nz + z1[1] * z2[2]),
        (bz * ux_ + tz * nx + z1[2] * z2[0], bz * uy_ + tz * ny + z1[2] * z2[1],
         bz * uz_ + tz * nz + z1[2] * z2[2]),
    )  # fmt: skip
    swing = S.from_matrix(m)
    upper_local = S.qmul(S.qconj(parent_upper), S.qmul(swing, upper_model))
    lower_model = S.qmul(bend, S.qmul(parent_lower, lower_local))
    lower_new = S.qmul(S.qconj(parent_lower), lower_model)
    # positions (forward kinematics below upper's parent)
    upper_to_lower_parent = S.qmul(S.qconj(upper_model), parent_lower)
    lower_model_old = S.qmul(parent_lower, lower_local)
    off1 = S.qrot(S.qconj(upper_model), ab)
    off2 = S.qrot(S.qconj(lower_model_old), bc)
    rot0 = S.qmul(parent_upper, upper_local)
    pos1 = S.add(a, S.qrot(rot0, off1))
    rot1 = S.qmul(rot0, S.qmul(upper_to_lower_parent, lower_new))
    pos2 = S.add(pos1, S.qrot(rot1, off2))
    error = S.norm(S.sub(pos2, target))
    tol = 1e-6 * reach if tolerance is None else float(tolerance)
    return S.result(np.array([upper_local, lower_new]), np.array([a, pos1, pos2]), error, tol, 0)
