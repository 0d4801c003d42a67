"""Skinning matrices and linear blend skinning (glTF's skinning), vectorized over frames.

The blended matrix of a vertex is ``sum_i w_i * palette[joints_i]``; its point is
``blended @ (p, 1)``. Both are linear, so for one rest mesh and many frames the whole job is
one sparse-times-dense product: ``K (V, 4J) @ palette (4J, 3F)`` with
``K[v, 4 j + b] = sum of w_vi * (p_v, 1)_b over the slots i naming joint j``, about 16
multiply-adds per vertex and frame whatever the joint count. Conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
from typing import Any, overload

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, DTypeLike

import armatura._kernels as _kernels
from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.skin._inputs import (
    SkinInputs,
    batch_major,
    batch_shape,
    blend,
    check_out,
    flat_batch,
    matrices,
    normalized,
    out_dtype,
    skin_inputs,
    vertex_major,
    weight_matrix,
)

__all__ = ["palette", "skin_lbs"]


def palette(joint_model: ArrayLike, inverse_bind: ArrayLike) -> Float:
    """Skinning matrices ``joint_model @ inverse_bind``: ``(..., J, 4, 4)``.

    ``joint_model (..., J, 4, 4)`` are the joints' model-space matrices, e.g. from
    :func:`armatura.skeleton.local_to_model`, one set per frame (glTF's joint world matrices:
    the skinned vertices come out in the space of these matrices); ``inverse_bind (J, 4, 4)``
    the inverse bind matrices (glTF ``skin.inverseBindMatrices``; identity when absent).
    As glTF specifies, the skinned mesh node's own transform is *not* applied: the joints
    alone place a skinned mesh.
    """
    model = matrices(joint_model, "joint_model")
    ibm = matrices(inverse_bind, "inverse_bind")
    if model.shape[-3] != ibm.shape[-3]:
        raise ValidationError(
            f"inverse_bind: expected {model.shape[-3]} matrices (one per joint of joint_model), "
            f"got {ibm.shape}"
        )
    batch_shape("palette", model.shape[:-3], ibm.shape[:-3])
    return np.matmul(model, ibm)


@overload
def skin_lbs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: None = None,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> Float: ...


@overload
def skin_lbs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: ArrayLike,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> tuple[Float, Float]: ...


def skin_lbs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    *,
    normals: ArrayLike | None = None,
    dtype: DTypeLike = np.float64,
    out: np.ndarray | None = None,
) -> Float | tuple[Float, Float]:
    """Linear blend skinning of ``positions`` by ``palette``.

    ``positions`` is ``(V, 3)`` (a rest mesh) or ``(..., V, 3)`` (e.g. morphed positions per
    frame); ``joints (V, I)`` integer indices into the palette's joints and ``weights (V, I)``
    the non-negative weights of each vertex's ``I`` influences (glTF ``JOINTS_n`` /
    ``WEIGHTS_n``); ``palette (..., J, 4, 4)`` the skinning matrices of each frame (see
    :func:`palette`). Batch axes of positions and palette broadcast. Returns positions
    ``(..., V, 3)``, or ``(positions, normals)`` when ``normals (..., V, 3)`` are given: those
    go through the inverse transpose of each blended matrix and are renormalized (a blend
    that collapses a normal to zero length gives a zero normal).

    Weight rows that do not sum to 1 within glTF's tolerance are used as given (as a glTF
    renderer would) with an :class:`~armatura.errors.ArmaturaWarning`; see
    :func:`armatura.skin.normalize_weights`.

    ``dtype=np.float32`` returns float32 arrays (half the memory traffic of the output): the
    float64 result rounded once, so each component is within 2^-24 of it relatively
    (docs/kernels.md).

    ``out``: a C-contiguous, writeable array of the result's shape and ``dtype`` that
    receives the skinned positions (and is returned), as numpy's ``out=``: a loop over a
    dataset or a render loop reuses one buffer instead of having fresh memory for every call
    (past 32 MiB, glibc's largest reused block, the system maps and clears new pages each
    time: about as much again as writing the result). It must not overlap the inputs.
    """
    kind = out_dtype(dtype)
    inp = skin_inputs(positions, joints, weights, palette, normals)
    if out is not None:
        check_out(out, kind, inp)
    fast = _compiled(inp, kind, out)
    if fast is not None:
        points, normal = fast
        return points if normal is None else (points, normal)
    result, normal = _numpy_lbs(inp)
    if out is not None:
        np.copyto(out, result)
        result = out
    if normal is None:
        return result.astype(kind, copy=False)
    return result.astype(kind, copy=False), normal.astype(kind, copy=False)


def _numpy_lbs(inp: SkinInputs) -> tuple[Float, Float | None]:
    """The numpy path of :func:`skin_lbs`: positions and normals (None when not asked)."""
    pal = flat_batch(inp.palette, inp.batch, 3)  # (nb, J, 4, 4)
    pos = flat_batch(inp.positions, inp.batch, 2)  # (nq, V, 3)
    count = pos.shape[1]
    blended = None
    if pos.shape[0] == 1:
        homogeneous = np.concatenate([pos[0], np.ones((count, 1))], axis=1)
        out = batch_major(_sparse_apply(homogeneous, inp.joints, inp.weights, pal))
    else:
        blended = _blended(inp.joints, inp.weights, pal, rows=3, cols=4)  # (V, 12, nb)
        p = vertex_major(pos)  # (V, 3, nq)
        comps = [
            blended[:, 4 * r] * p[:, 0]
            + blended[:, 4 * r + 1] * p[:, 1]
            + blended[:, 4 * r + 2] * p[:, 2]
            + blended[:, 4 * r + 3]
            for r in range(3)
        ]
        out = batch_major(np.stack(comps, axis=-1))
    out = _spread(out, inp.batch)
    if inp.normals is None:
        return out, None
    nrm = flat_batch(inp.normals, inp.batch, 2)  # (nn, V, 3)
    if nrm.shape[0] == 1:
        normal = _normals_by_tangents(nrm[0], inp.joints, inp.weights, pal)
    else:
        if blended is None:
            blended = _blended(inp.joints, inp.weights, pal, rows=3, cols=4)
        a = [blended[:, 4 * r + c] for r in range(3) for c in range(3)]
        n = vertex_major(nrm)  # (V, 3, nn)
        nx, ny, nz = normalized(*cofactor_apply(a, n[:, 0], n[:, 1], n[:, 2]))
        normal = batch_major(np.stack(np.broadcast_arrays(nx, ny, nz), axis=-1))
    return out, _spread(normal, inp.batch)


def _compiled(
    inp: SkinInputs, dtype: Any, into: np.ndarray | None = None
) -> tuple[Float, Float | None] | None:
    """:func:`skin_lbs` by the compiled kernels (the positions into ``into`` when given), or
    None for the numpy path (small jobs, numba absent or switched off)."""
    frames = math.prod(inp.batch)
    count = inp.positions.shape[-2]
    work = frames * count
    if (family := _kernels.load("skinning", work)) is None:
        return None
    given = flat_batch(inp.palette, inp.batch, 3)  # (F or 1, J, 4, 4)
    pal = given
    if pal.shape[0] != frames:  # one palette for many position sets: the kernels want F
        pal = np.broadcast_to(pal, (frames, *pal.shape[1:]))
    joint_count = pal.shape[1]
    joints = _kernels.flat(inp.joints, np.int32)
    weights = _kernels.flat(inp.weights)
    pos = flat_batch(inp.positions, inp.batch, 2)
    out = np.empty((frames, count, 3), dtype=dtype) if into is None else into
    stream = _kernels.streaming(out.nbytes)  # outputs larger than the caches
    fresh = (out,) if into is None else ()  # a caller's out= buffer is left alone
    if pos.shape[0] == 1:
        width = -(-inp.joints.shape[1] // 4) * 4  # the kernel takes slots in fours
        kv, index = _kernels.aligned(count * width * 4), np.empty(count * width, dtype=np.int32)
        family.point_inputs(_kernels.flat(pos[0]), joints, weights, kv, index)
        chunk = int(family.point_chunk(frames))
        points = _kernels.aligned(-(-frames // chunk) * chunk * joint_count * 12)
        family.point_rows(_kernels.flat(given), frames, joint_count, points)
        args: tuple[Any, ...] = (kv, index, points, out.reshape(-1))
        _kernels.run(family, "lbs_points", work, *args, frames, stream, tail=(0, count),
                     fresh=fresh)  # fmt: skip
    else:
        block = family.frame_block(joint_count, 12, frames)
        table = _kernels.flat_aligned(
            pal[:, :, :3, :].reshape(frames, joint_count, 12).transpose(1, 2, 0)
        )
        args = (_kernels.flat(pos), joints, weights, table, out.reshape(-1), frames, block)
        _kernels.run(family, "lbs_points_batched", work, *args, stream, tail=(0, count),
                     fresh=fresh)  # fmt: skip
    normal = None
    if inp.normals is not None:
        nrm = flat_batch(inp.normals, inp.batch, 2)
        block = family.frame_block(joint_count, 9, frames)
        table = _kernels.flat_aligned(
            pal[:, :, :3, :3].reshape(frames, joint_count, 9).transpose(1, 2, 0)
        )
        normal = np.empty((frames, count, 3), dtype=dtype)
        args = (_kernels.flat(nrm), joints, weights, table, normal.reshape(-1), frames, block)
        _kernels.run(family, "lbs_normals", work, *args, stream, tail=(0, count),
                     fresh=(normal,))  # fmt: skip
        normal = normal.reshape(*inp.batch, count, 3)
    return (out.reshape(*inp.batch, count, 3) if into is None else into), normal


def _spread(x: Float, batch: tuple[int, ...]) -> Float:
    """``(k, V, 3)`` with ``k`` 1 or the size of ``batch`` as ``(*batch, V, 3)``."""
    if x.shape[0] != math.prod(batch):
        x = np.broadcast_to(x, (math.prod(batch), *x.shape[1:])).copy()
    return x.reshape(*batch, *x.shape[1:])


def _sparse_apply(vectors: Float, joints: np.ndarray, weights: Float, pal: Float) -> Float:
    """``sum_i w_i pal[:, joint_i, :3, :k] @ vectors[v]`` for ``vectors (V, k)`` (``k = 4``:
    homogeneous points, ``k = 3``: directions) and palettes ``(n, J, 4, 4)``: ``(V, n, 3)``.

    One sparse product ``K (V, kJ) @ dense (kJ, 3n)``, ``K[v, k j + b] = w_vi vectors[v, b]``.
    """
    count, k = vectors.shape
    slots = joints.shape[1]
    n, joint_count = pal.shape[:2]
    data = (weights[:, :, None] * vectors[:, None, :]).ravel()
    indices = (joints[:, :, None] * k + np.arange(k, dtype=np.int32)).ravel()
    indptr = np.arange(0, count * slots * k + 1, slots * k, dtype=np.int64)
    sparse = scipy.sparse.csr_array((data, indices, indptr), shape=(count, k * joint_count))
    # (n, J, 3, k) -> (J, k, n, 3) -> (kJ, 3n): row k j + b, column 3 f + a is pal[f, j, a, b]
    dense = np.ascontiguousarray(pal[:, :, :3, :k].transpose(1, 3, 0, 2))
    return np.asarray(sparse @ dense.reshape(k * joint_count, -1)).reshape(count, n, 3)


def _normals_by_tangents(normals: Float, joints: np.ndarray, weights: Float, pal: Float) -> Float:
    """Skinned normals of one rest set ``(V, 3)``: ``(n, V, 3)``, unit length.

    With ``(t1, t2, n)`` a right-handed orthonormal frame, ``cof(A) n = A t1 x A t2`` and
    ``sign(det A) = sign((A t1 x A t2) . A n)``: three linear blends (one sparse product)
    give the inverse transpose without forming any blended matrix.
    """
    count = normals.shape[0]
    unit = np.stack(normalized(normals[:, 0], normals[:, 1], normals[:, 2]), axis=-1)
    helper = np.where((np.abs(unit[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = np.cross(helper, unit)
    t1 = np.stack(normalized(t1[:, 0], t1[:, 1], t1[:, 2]), axis=-1)
    t2 = np.cross(unit, t1)
    stacked = np.concatenate([t1, t2, unit])  # (3V, 3)
    tiled_j = np.concatenate([joints] * 3)
    tiled_w = np.concatenate([weights] * 3)
    moved = _sparse_apply(stacked, tiled_j, tiled_w, pal).reshape(3, count, -1, 3)
    a, b, c = moved[0], moved[1], moved[2]  # (V, n, 3) each
    x = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    y = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    z = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    sign = np.where(x * c[..., 0] + y * c[..., 1] + z * c[..., 2] < 0.0, -1.0, 1.0)
    x, y, z = normalized(sign * x, sign * y, sign * z)  # a zero input normal stays zero
    return batch_major(np.stack([x, y, z], axis=-1))


def _blended(joints: np.ndarray, weights: Float, pal: Float, *, rows: int, cols: int) -> Float:
    """Blended ``pal[..., :rows, :cols]`` per vertex, vertex-major ``(V, rows * cols, n)``."""
    n, joint_count = pal.shape[:2]
    part = pal[:, :, :rows, :cols].reshape(n, joint_count, rows * cols)
    return blend(weight_matrix(joints, weights, joint_count), np.moveaxis(part, 0, -1))


def cofactor_apply(a: list[Float], x: Float, y: Float, z: Float) -> tuple[Float, Float, Float]:
    """``sign(det A) * cof(A) @ (x, y, z)``: the inverse transpose of ``A`` (row-major list of
    9 component arrays) up to the positive factor ``1 / |det A|``, defined even when ``A`` is
    singular. The rows of ``cof(A)`` are ``a1 x a2, a2 x a0, a0 x a1``."""
    a00, a01, a02, a10, a11, a12, a20, a21, a22 = a
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    c10, c11, c12 = a21 * a02 - a22 * a01, a22 * a00 - a20 * a02, a20 * a01 - a21 * a00
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    sign = np.where(a00 * c00 + a01 * c01 + a02 * c02 < 0.0, -1.0, 1.0)
    return (
        sign * (c00 * x + c01 * y + c02 * z),
        sign * (c10 * x + c11 * y + c12 * z),
        sign * (c20 * x + c21 * y + c22 * z),
    )
