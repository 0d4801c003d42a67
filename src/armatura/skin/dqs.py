"""Dual-quaternion skinning (Kavan, Collins, Zara, O'Sullivan 2007, "Skinning with dual
quaternions"), vectorized over vertices and frames.

Each skinning matrix ``[R | t]`` becomes a unit dual quaternion ``r + eps d`` with
``d = (t, 0) r / 2``; a vertex blends its influences' dual quaternions linearly (after flipping
each into the hemisphere of its heaviest influence's real part: ``q`` and ``-q`` are the same
rotation, and mixing signs is the antipodality artefact), normalizes by the real part, and
applies the rigid transform. Unlike linear blending, a twist keeps the mesh's cross-section
(no "candy wrapper"). Conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, DTypeLike

import armatura._kernels as _kernels
from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.math import quat
from armatura.skin._inputs import (
    SkinInputs,
    batch_major,
    blend,
    check_out,
    flat_batch,
    normalized,
    out_dtype,
    skin_inputs,
    vertex_major,
    weight_matrix,
)
from armatura.skin.lbs import cofactor_apply

__all__ = ["skin_dqs"]

Scale = Literal["error", "split"]


@overload
def skin_dqs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: None = None,
    scale: Scale = "error",
    rigid_tolerance: float = 1e-5,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> Float: ...


@overload
def skin_dqs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: ArrayLike,
    scale: Scale = "error",
    rigid_tolerance: float = 1e-5,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> tuple[Float, Float]: ...


def skin_dqs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: ArrayLike | None = None,
    scale: Scale = "error",
    rigid_tolerance: float = 1e-5,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> Float | tuple[Float, Float]:
    """Dual-quaternion skinning; arguments, shapes and result as :func:`~armatura.skin.skin_lbs`.

    Dual quaternions carry rotation and translation only. With ``scale="error"`` (the
    default) a palette matrix whose 3x3 part is not a rotation (``max |A^T A - I| >
    rigid_tolerance``) is a ValidationError. ``scale="split"`` is the two-phase skinning of
    Kavan et al. (section 4.2): each matrix is split by polar decomposition ``A = R S``, the
    scale/shear parts ``S`` are blended linearly and applied first, then the rigid parts by
    dual quaternions (exact for rigid palettes). A mirroring or singular matrix
    (``det <= 0``) is always an error. Each vertex needs at least one non-zero weight.
    Normals are rotated (after ``S^-T`` with ``"split"``) and renormalized. ``dtype`` and
    ``out``: as :func:`~armatura.skin.skin_lbs` (float32 results are the float64 ones rounded
    once; ``out`` receives the positions).
    """
    kind = out_dtype(dtype)
    if scale not in ("error", "split"):
        raise ValidationError(f"scale: expected 'error' or 'split', got {scale!r}")
    if not (np.isfinite(rigid_tolerance) and rigid_tolerance >= 0):
        raise ValidationError(
            f"rigid_tolerance: expected a finite number >= 0, got {rigid_tolerance}"
        )
    inp = skin_inputs(positions, joints, weights, palette, normals, need_weight=True)
    if out is not None:
        check_out(out, kind, inp)
    j, w = inp.joints, inp.weights
    pal = flat_batch(inp.palette, inp.batch, 3)  # (nb, J, 4, 4)
    rotation, pre = _rigid_parts(pal, scale, rigid_tolerance, inp.palette.shape[:-3])
    dual = _dual_quaternions(rotation, pal[:, :, :3, 3])  # (J, 8, nb)
    fast = _compiled(inp, dual, pre, kind, out)
    if fast is not None:
        points, normal = fast
        return points if normal is None else (points, normal)
    wmat = weight_matrix(j, w, pal.shape[1])
    b = blend(wmat, dual)  # (V, 8, nb)
    _fix_antipodes(b, dual, j, w)
    pos = vertex_major(flat_batch(inp.positions, inp.batch, 2))  # (V, 3, nq)
    nrm = None if inp.normals is None else vertex_major(flat_batch(inp.normals, inp.batch, 2))
    stretch = None
    if pre is not None:
        stretch = blend(wmat, np.moveaxis(pre.reshape(*pre.shape[:2], 9), 0, -1))  # (V, 9, nb)
    count = pos.shape[0]
    n = math.prod(inp.batch)
    rows_out = np.empty((count, n, 3))
    out_normals = None if nrm is None else np.empty((count, n, 3))
    for start in range(0, count, BLOCK):  # blocks of vertices: the working set stays in cache
        rows = slice(start, start + BLOCK)
        _apply(
            b[rows],
            pos[rows],
            None if stretch is None else stretch[rows],
            None if nrm is None else nrm[rows],
            rows_out[rows],
            None if out_normals is None else out_normals[rows],
        )
    skinned = batch_major(rows_out).reshape(*inp.batch, count, 3).astype(kind, copy=False)
    if out is not None:
        np.copyto(out, skinned)
        skinned = out
    if out_normals is None:
        return skinned
    return skinned, batch_major(out_normals).reshape(*inp.batch, count, 3).astype(kind, copy=False)


def _compiled(
    inp: SkinInputs, dual: Float, pre: Float | None, dtype: Any, into: np.ndarray | None = None
) -> tuple[Float, Float | None] | None:
    """:func:`skin_dqs` from the dual quaternions ``(J, 8, nb)`` (and the ``split`` factors
    ``pre (nb, J, 3, 3)``) by the compiled kernel (the positions into ``into`` when given),
    or None for the numpy path."""
    frames = math.prod(inp.batch)
    count = inp.positions.shape[-2]
    work = frames * count
    if (family := _kernels.load("skinning", work)) is None:
        return None
    joint_count = dual.shape[0]
    if dual.shape[2] != frames:  # one palette for many position sets: the kernel wants F
        dual = np.broadcast_to(dual, (joint_count, 8, frames))
    stretch = np.empty(0)
    if pre is not None:
        table = np.moveaxis(pre.reshape(pre.shape[0], joint_count, 9), 0, -1)
        stretch = _kernels.flat_aligned(np.broadcast_to(table, (joint_count, 9, frames)))
    w = inp.weights
    pivot = inp.joints[np.arange(count), np.argmax(w, axis=1)]
    pos = _kernels.flat(flat_batch(inp.positions, inp.batch, 2))
    nrm = np.empty(0)
    if inp.normals is not None:
        nrm = _kernels.flat(flat_batch(inp.normals, inp.batch, 2))
    out = np.empty((frames, count, 3), dtype=dtype) if into is None else into
    normal = np.empty((frames, count, 3) if inp.normals is not None else 0, dtype=dtype)
    block = family.frame_block(joint_count, 8 + (9 if pre is not None else 0), frames)
    args = (
        _kernels.flat_aligned(dual), stretch, _kernels.flat(inp.joints, np.int32), _kernels.flat(w),
        _kernels.flat(pivot, np.int32), pos, nrm, out.reshape(-1), normal.reshape(-1),
        frames, block,
    )  # fmt: skip
    stream = _kernels.streaming(out.nbytes)  # outputs larger than the caches
    fresh = (normal,) if into is not None else (out, normal)  # a caller's out= is left alone
    _kernels.run(family, "dqs", work, *args, stream, tail=(0, count), fresh=fresh)
    skinned = out.reshape(*inp.batch, count, 3) if into is None else into
    if inp.normals is None:
        return skinned, None
    return skinned, normal.reshape(*inp.batch, count, 3)


#: vertices per block of the final per-vertex arithmetic (about 20 arrays of BLOCK x frames)
BLOCK = 256


def _apply(
    b: Float,
    pos: Float,
    stretch: Float | None,
    nrm: Float | None,
    out: Float,
    out_normals: Float | None,
) -> None:
    """Normalize blended dual quaternions ``b (v, 8, n)`` and apply them to ``pos (v, 3, nq)``
    (after the blended ``stretch (v, 9, n)``), into ``out (v, n, 3)``; likewise normals."""
    length = np.sqrt(np.sum(b[:, :4] ** 2, axis=1))  # > 0: the pivot's weight is positive
    c = b / length[:, None, :]
    x, y, z, s = c[:, 0], c[:, 1], c[:, 2], c[:, 3]
    ex, ey, ez, es = c[:, 4], c[:, 5], c[:, 6], c[:, 7]
    px, py, pz = pos[:, 0], pos[:, 1], pos[:, 2]
    if stretch is not None:
        px, py, pz = (
            stretch[:, 3 * r] * px + stretch[:, 3 * r + 1] * py + stretch[:, 3 * r + 2] * pz
            for r in range(3)
        )
    rx, ry, rz = _rotate(x, y, z, s, px, py, pz)
    # translation 2 (s e_v - e_s c_v + c_v x e_v), Kavan et al. eq. (4)
    out[..., 0] = rx + 2.0 * (s * ex - es * x + y * ez - z * ey)
    out[..., 1] = ry + 2.0 * (s * ey - es * y + z * ex - x * ez)
    out[..., 2] = rz + 2.0 * (s * ez - es * z + x * ey - y * ex)
    if nrm is None or out_normals is None:
        return
    nx, ny, nz = nrm[:, 0], nrm[:, 1], nrm[:, 2]
    if stretch is not None:
        nx, ny, nz = cofactor_apply([stretch[:, k] for k in range(9)], nx, ny, nz)
    nx, ny, nz = normalized(*_rotate(x, y, z, s, nx, ny, nz))
    out_normals[..., 0], out_normals[..., 1], out_normals[..., 2] = nx, ny, nz


def _rotate(
    x: Float, y: Float, z: Float, s: Float, vx: Float, vy: Float, vz: Float
) -> tuple[Float, Float, Float]:
    """``v + 2 q_v x (q_v x v + s v)``: rotation by the unit quaternion ``(x, y, z, s)``."""
    ux = y * vz - z * vy + s * vx
    uy = z * vx - x * vz + s * vy
    uz = x * vy - y * vx + s * vz
    return (
        vx + 2.0 * (y * uz - z * uy),
        vy + 2.0 * (z * ux - x * uz),
        vz + 2.0 * (x * uy - y * ux),
    )


def _rigid_parts(
    pal: Float, scale: Scale, tolerance: float, batch: tuple[int, ...]
) -> tuple[Float, Float | None]:
    """Rotations ``(n, J, 3, 3)`` of the palette and, for ``"split"``, the symmetric
    scale/shear factors ``S`` of ``A = R S`` (else None)."""
    basis = pal[:, :, :3, :3]
    det = np.linalg.det(basis)

    def where(flat: int) -> str:
        f, joint = divmod(flat, pal.shape[1])
        at = f" at batch index {tuple(int(k) for k in np.unravel_index(f, batch))}" if batch else ""
        return f"joint {joint}{at}"

    if np.any(det <= 0.0):
        raise ValidationError(
            f"palette: {where(int(np.argmax(det <= 0.0)))} has determinant "
            f"{det.reshape(-1)[np.argmax(det.reshape(-1) <= 0)]:.6g}; dual quaternions cannot "
            "mirror or collapse (use skin_lbs)"
        )
    if scale == "split":
        u, sigma, vt = np.linalg.svd(basis)
        return u @ vt, (np.swapaxes(vt, -1, -2) * sigma[..., None, :]) @ vt
    gram = np.swapaxes(basis, -1, -2) @ basis
    error = np.max(np.abs(gram - np.eye(3)), axis=(-2, -1)).reshape(-1)
    if error.size and np.max(error) > tolerance:
        worst = int(np.argmax(error))
        raise ValidationError(
            f"palette: {where(worst)} is not rigid (max |A^T A - I| = {error[worst]:.3g}, "
            f"expected <= rigid_tolerance {tolerance:g}); dual quaternions carry rotation and "
            "translation only: pass scale='split' or use skin_lbs"
        )
    return basis, None


def _dual_quaternions(rotation: Float, translation: Float) -> Float:
    """Unit dual quaternions ``(J, 8, n)`` (real x y z w, dual x y z w) of rigid transforms
    ``(n, J, .)``; each frame's real parts flipped into the hemisphere of joint 0 so that
    few influence pairs need the antipodality fix."""
    real = quat.from_matrix(rotation)  # (n, J, 4)
    real = real * np.where(np.sum(real * real[:, :1], axis=-1) < 0.0, -1.0, 1.0)[..., None]
    pure = np.concatenate([translation, np.zeros((*translation.shape[:-1], 1))], axis=-1)
    dual = 0.5 * quat.multiply(pure, real)
    return np.ascontiguousarray(np.moveaxis(np.concatenate([real, dual], axis=-1), 0, -1))


def _fix_antipodes(b: Float, dual: Float, joints: np.ndarray, weights: Float) -> None:
    """Turn the plain blend ``b (V, 8, n)`` into the hemisphere-consistent one, in place.

    Influence ``i`` of vertex ``v`` must enter with the sign of ``dot(real_i, real_pivot)``,
    the pivot being the vertex's heaviest influence. The dot depends only on the joint pair
    and the frame, so it is computed once per distinct pair; influences whose pair is
    antipodal in some frame are subtracted twice there.
    """
    count, slots = joints.shape
    joint_count = dual.shape[0]
    pivot = joints[np.arange(count), np.argmax(weights, axis=1)].astype(np.int64)
    codes = joints.astype(np.int64) * joint_count + pivot[:, None]  # (V, I)
    live = (weights > 0) & (joints != pivot[:, None])
    if not np.any(live):
        return
    pairs, inverse = np.unique(codes[live], return_inverse=True)
    a, p = np.divmod(pairs, joint_count)
    negative = np.einsum("ukn,ukn->un", dual[a, :4], dual[p, :4]) < 0.0  # (U, n)
    flagged = np.any(negative, axis=1)
    if not np.any(flagged):
        return
    pair_of = np.full((count, slots), -1, dtype=np.int64)
    pair_of[live] = inverse
    for i in range(slots):
        rows = np.flatnonzero((pair_of[:, i] >= 0) & flagged[np.maximum(pair_of[:, i], 0)])
        if rows.size == 0:
            continue
        hit, frame = np.nonzero(negative[pair_of[rows, i]])  # the (vertex, frame) to flip
        v = rows[hit]
        b[v, :, frame] -= (2.0 * weights[v, i])[:, None] * dual[joints[v, i], :, frame]
