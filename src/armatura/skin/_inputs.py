"""The door of the skinning functions: argument checks and the array layouts they share.

Every skinning kernel works in a vertex-major layout: a per-vertex, per-frame quantity is
``(V, k, B)`` with ``B`` the flattened batch (frames), so the sparse product ``W @ palette``
(vertices x joints, times joints x everything else) does the blending in one call and the
per-component arithmetic runs on contiguous ``(V, B)`` rows. :func:`batch_major` turns the
result around into the batch-first ``(B, V, 3)`` of the public API.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura._checks import check_out as checked_out
from armatura.errors import ArmaturaWarning, ValidationError

#: glTF 2.0, "Skinned Mesh Attributes": the validator's threshold on ``|sum - 1|`` is 2e-7
#: times the number of non-zero weights of the vertex
GLTF_WEIGHT_TOLERANCE = 2e-7


@dataclass(frozen=True, slots=True)
class SkinInputs:
    """Checked inputs of ``skin_lbs`` / ``skin_dqs``; ``batch`` is the broadcast output batch."""

    positions: Float  # (*qb, V, 3)
    joints: NDArray[np.int32]  # (V, I)
    weights: Float  # (V, I)
    palette: Float  # (*pb, J, 4, 4)
    normals: Float | None  # (*nb, V, 3)
    batch: tuple[int, ...]


_AFFINE_ROW = np.array([0.0, 0.0, 0.0, 1.0])


def finite(arr: Float, name: str) -> None:
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf at {tuple(bad)}")


def vertex_array(x: ArrayLike, name: str, *, batched: bool = True) -> Float:
    """``(..., V, 3)`` (or ``(V, 3)`` when not ``batched``), finite."""
    arr = as_float(x, name, (3,))
    if arr.ndim < 2 or (not batched and arr.ndim != 2):
        want = "(..., V, 3)" if batched else "(V, 3)"
        raise ValidationError(f"{name}: expected shape {want}, got {arr.shape}")
    finite(arr, name)
    return arr


def matrices(x: ArrayLike, name: str) -> Float:
    """``(..., J, 4, 4)``, finite, last row ``0 0 0 1`` (affine)."""
    arr = as_float(x, name, (4, 4))
    if arr.ndim < 3:
        raise ValidationError(f"{name}: expected shape (..., J, 4, 4), got {arr.shape}")
    finite(arr, name)
    last = arr[..., 3, :]
    if last.size and np.abs(last - _AFFINE_ROW).max() > 1e-6:  # the index only on failure
        off = np.max(np.abs(last - _AFFINE_ROW), axis=-1)
        idx = np.unravel_index(int(np.argmax(off)), off.shape)
        raise ValidationError(
            f"{name}: expected affine matrices with last row [0, 0, 0, 1], got "
            f"{arr[idx][3].tolist()} at {idx} (column vectors, p' = M @ p; "
            "a row-major matrix needs transposing)"
        )
    return arr


def influences(
    joints: ArrayLike, weights: ArrayLike, vertex_count: int | None = None
) -> tuple[NDArray[np.int32], Float]:
    """``joints (V, I)`` as int32 and ``weights (V, I)`` as float64: finite, non-negative."""
    j = np.asarray(joints)
    if j.ndim != 2 or not (np.issubdtype(j.dtype, np.integer) or j.size == 0):
        raise ValidationError(f"joints: expected an integer array (V, I), got {j.dtype} {j.shape}")
    if j.shape[1] < 1:
        raise ValidationError(f"joints: expected at least one influence per vertex, got {j.shape}")
    if vertex_count is not None and j.shape[0] != vertex_count:
        raise ValidationError(
            f"joints: expected {vertex_count} rows (one per vertex), got {j.shape}"
        )
    w = as_float(weights, "weights")
    if w.shape != j.shape:
        raise ValidationError(f"weights: expected shape {j.shape} (as joints), got {w.shape}")
    finite(w, "weights")
    if np.any(w < 0):
        v, i = np.argwhere(w < 0)[0]
        raise ValidationError(
            f"weights: expected non-negative weights (glTF), got {w[v, i]} at vertex {v}, slot {i}"
        )
    if np.any(j < 0) or np.any(j > np.iinfo(np.int32).max):
        raise ValidationError(f"joints: expected indices >= 0, got {int(j.min())}")
    return j.astype(np.int32), w


def row_sums(weights: Float) -> Float:
    """``weights (..., I)`` summed over its last axis (slot by slot: a reduction over a short
    last axis is several times slower in numpy)."""
    sums = weights[..., 0].copy()
    for i in range(1, weights.shape[-1]):
        sums += weights[..., i]
    return sums


def off_rows(weights: Float, tolerance: float, sums: Float) -> NDArray[np.bool_]:
    """Rows whose sum (``sums``, :func:`row_sums`) misses 1 by more than ``tolerance`` per
    non-zero weight (at least one)."""
    miss = np.abs(sums - 1.0)
    if not miss.size or miss.max() <= tolerance:  # within the least tolerance: none is off
        return np.zeros(miss.shape, dtype=bool)
    nonzero = np.maximum(np.count_nonzero(weights, axis=-1), 1)
    return miss > tolerance * nonzero


def warn_sums(
    weights: Float,
    *,
    tolerance: float,
    action: str,
    stacklevel: int = 4,
    sums: Float | None = None,
) -> bool:
    """Warn (ArmaturaWarning) when rows do not sum to 1; True when any did not (``sums``:
    :func:`row_sums` of ``weights``, when already known)."""
    sums = row_sums(weights) if sums is None else sums
    bad = off_rows(weights, tolerance, sums)
    if not np.any(bad):
        return False
    worst = int(np.argmax(np.where(bad, np.abs(sums - 1.0), -1.0)))
    zero = int(np.count_nonzero(sums == 0.0))
    extra = f", {zero} with no weight at all" if zero else ""
    warnings.warn(
        f"weights: {int(bad.sum())} of {bad.size} vertices do not sum to 1 (row {worst} sums to "
        f"{sums.reshape(-1)[worst]:.9g}{extra}; glTF tolerance {tolerance:g} per non-zero "
        f"weight); {action}",
        ArmaturaWarning,
        stacklevel=stacklevel,
    )
    return True


def skin_inputs(
    positions: ArrayLike,
    joints: ArrayLike,
    weights: ArrayLike,
    palette: ArrayLike,
    normals: ArrayLike | None,
    *,
    need_weight: bool = False,
) -> SkinInputs:
    """Check the arguments of a skinning function; warn on weight rows not summing to 1.

    ``need_weight``: a vertex without any non-zero weight is an error (else it is part of
    the warning)."""
    pal = matrices(palette, "palette")
    pos = vertex_array(positions, "positions")
    j, w = influences(joints, weights, pos.shape[-2])
    joint_count = pal.shape[-3]
    if j.size and int(j.max()) >= joint_count:
        v, i = np.argwhere(j >= joint_count)[0]
        raise ValidationError(
            f"joints: expected indices < {joint_count} (the palette's joints), got {j[v, i]} "
            f"at vertex {v}, slot {i}"
        )
    nrm = None
    shapes = [pos.shape[:-2], pal.shape[:-3]]
    if normals is not None:
        nrm = vertex_array(normals, "normals")
        if nrm.shape[-2] != pos.shape[-2]:
            raise ValidationError(
                f"normals: expected {pos.shape[-2]} vertices (as positions), got {nrm.shape}"
            )
        shapes.append(nrm.shape[:-2])
    batch = batch_shape("skin", *shapes)
    sums = row_sums(w)
    if need_weight and not np.all(sums > 0):  # non-negative weights: a zero sum, none at all
        empty = ~(sums > 0)
        raise ValidationError(
            f"weights: vertex {int(np.argmax(empty))} has no non-zero weight "
            f"({int(empty.sum())} such vertices); expected at least one influence per vertex"
        )
    warn_sums(
        w,
        tolerance=GLTF_WEIGHT_TOLERANCE,
        action="used as given (see normalize_weights)",
        sums=sums,
    )
    return SkinInputs(pos, j, w, pal, nrm, batch)


def check_out(out: Any, kind: np.dtype[Any], inp: SkinInputs) -> None:
    """``out=`` of a skinning function: :func:`armatura._checks.check_out` of the positions'
    shape ``(*batch, V, 3)`` and dtype ``kind``, apart from the inputs."""
    shape = (*inp.batch, inp.positions.shape[-2], 3)
    checked_out(out, shape, kind, (inp.positions, inp.palette, inp.weights, inp.normals))


def out_dtype(dtype: object) -> np.dtype[Any]:
    """The ``dtype=`` of the skinning functions: float64 (the default) or float32."""
    try:
        kind = np.dtype(dtype)  # type: ignore[call-overload]
    except TypeError as exc:
        raise ValidationError(f"dtype: expected float64 or float32, got {dtype!r}") from exc
    if kind not in (np.float64, np.float32):
        raise ValidationError(f"dtype: expected float64 or float32, got {kind}")
    return kind


def batch_shape(name: str, *shapes: tuple[int, ...]) -> tuple[int, ...]:
    """The broadcast of batch ``shapes``; ValidationError when they do not broadcast."""
    try:
        return tuple(np.broadcast_shapes(*shapes))
    except ValueError as exc:
        listed = ", ".join(str(s) for s in shapes)
        raise ValidationError(f"{name}: batch shapes do not broadcast: {listed}") from exc


def flat_batch(arr: Float, batch: tuple[int, ...], element: int) -> Float:
    """``arr (*b, *element_shape)`` with ``b`` broadcasting to ``batch`` as ``(n, *element)``,
    ``n`` being 1 (no batch to speak of) or the size of ``batch`` (broadcast when needed)."""
    own = arr.shape[: arr.ndim - element]
    if math.prod(own) == 1:
        return arr.reshape(1, *arr.shape[arr.ndim - element :])
    if own != batch:
        arr = np.broadcast_to(arr, (*batch, *arr.shape[arr.ndim - element :]))
    return arr.reshape(math.prod(batch), *arr.shape[arr.ndim - element :])


def vertex_major(arr: Float) -> Float:
    """``(n, V, k)`` to ``(V, k, n)``, contiguous (the kernels' layout for per-vertex data)."""
    return np.ascontiguousarray(np.moveaxis(arr, 0, -1))


def weight_matrix(
    joints: NDArray[np.int32], weights: Float, joint_count: int
) -> scipy.sparse.csr_array:
    """Sparse ``W (V, J)`` with ``W[v, joints[v, i]] += weights[v, i]`` (CSR)."""
    count, slots = joints.shape
    indptr = np.arange(0, count * slots + 1, slots, dtype=np.int64)
    return scipy.sparse.csr_array(
        (weights.ravel(), joints.ravel(), indptr), shape=(count, joint_count)
    )


def blend(w: scipy.sparse.csr_array, per_joint: Float) -> Float:
    """``sum_j W[v, j] * per_joint[j, ...]``: ``W (V, J)`` sparse, ``per_joint (J, *rest)``."""
    rest = per_joint.shape[1:]
    out = w @ np.ascontiguousarray(per_joint).reshape(per_joint.shape[0], -1)
    return np.asarray(out).reshape(w.shape[0], *rest)


def batch_major(xyz: Float) -> Float:
    """``(V, n, 3)`` to contiguous ``(n, V, 3)``: a transpose of 24-byte elements (faster than
    moving three interleaved float64 axes)."""
    v, n = xyz.shape[:2]
    cells = np.ascontiguousarray(xyz).view(np.dtype((np.void, 24))).reshape(v, n)
    return np.ascontiguousarray(cells.T).view(np.float64).reshape(n, v, 3)


def normalized(x: Float, y: Float, z: Float) -> tuple[Float, Float, Float]:
    """Unit vectors from components; zero-length ones stay zero."""
    length = np.sqrt(x * x + y * y + z * z)
    inv = np.divide(1.0, length, out=np.zeros_like(length), where=length > 0)
    return x * inv, y * inv, z * inv
