"""The binary side of the glTF writer: accessors, buffer views, float32 data, GLB packing.

Internal to :mod:`armatura.io.gltf.writer`. Every array goes into one buffer, each accessor in
its own 4-byte aligned buffer view (tightly packed, so no ``byteStride`` is needed); vertex
data get target 34962 (ARRAY_BUFFER), indices 34963 (ELEMENT_ARRAY_BUFFER), animation data
and inverse bind matrices none. Identical accessors (same bytes, type and use) are written
once, so every track of a BVH clip shares one time accessor.
"""

from __future__ import annotations

import hashlib
import json
import struct
from typing import Any

import numpy as np
from numpy.typing import NDArray

from armatura.errors import ValidationError

__all__ = [
    "ARRAY_BUFFER",
    "ELEMENT_ARRAY_BUFFER",
    "Buffers",
    "glb",
    "normalized_quats",
    "normalized_weights",
    "unit_vectors",
]

ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
_COMPONENT = {
    np.dtype(np.int8): 5120,
    np.dtype(np.uint8): 5121,
    np.dtype(np.int16): 5122,
    np.dtype(np.uint16): 5123,
    np.dtype(np.uint32): 5125,
    np.dtype(np.float32): 5126,
}
_TYPE = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4", 16: "MAT4"}
_ULPS = 4e-7  # a float32 quaternion this close to unit length is written as it is


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


class Buffers:
    """Collects accessors and buffer views over one binary buffer."""

    def __init__(self) -> None:
        self.accessors: list[dict[str, Any]] = []
        self.views: list[dict[str, Any]] = []
        self._chunks: list[bytes] = []
        self._length = 0
        self._seen: dict[tuple[Any, ...], int] = {}

    def add(
        self,
        data: NDArray[Any],
        *,
        use: str,
        target: int | None = None,
        bounds: bool = False,
    ) -> int:
        """Index of an accessor holding ``data`` (``(N,)``, ``(N, k)`` or ``(N, 4, 4)``).

        ``data`` is already in the output dtype; matrices are given row-major as numpy holds
        them and written column-major. ``bounds`` adds exact ``min`` / ``max``.
        """
        arr = np.asarray(data)
        count = arr.shape[0]
        if arr.ndim == 3:  # (N, 4, 4) matrices, column-major in the file
            arr = np.ascontiguousarray(np.swapaxes(arr, 1, 2)).reshape(count, 16)
        elif arr.ndim == 1:
            arr = arr.reshape(count, 1)
        width = arr.shape[1]
        payload = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<")).tobytes()
        key = (hashlib.sha1(payload).digest(), arr.dtype.str, width, use, target, bounds)
        if key in self._seen:
            return self._seen[key]
        view: dict[str, Any] = {"buffer": 0, "byteOffset": self._length, "byteLength": len(payload)}
        if target is not None:
            view["target"] = target
        self._chunks.append(_pad(payload, b"\0"))
        self._length += len(self._chunks[-1])
        self.views.append(view)
        accessor: dict[str, Any] = {
            "bufferView": len(self.views) - 1,
            "componentType": _COMPONENT[arr.dtype],
            "count": int(count),
            "type": _TYPE[width],
        }
        if bounds:
            accessor["min"] = [_number(v, arr.dtype) for v in arr.min(axis=0)]
            accessor["max"] = [_number(v, arr.dtype) for v in arr.max(axis=0)]
        self.accessors.append(accessor)
        self._seen[key] = len(self.accessors) - 1
        return len(self.accessors) - 1

    def _view(self, payload: bytes) -> int:
        self._chunks.append(_pad(payload, b"\0"))
        self.views.append({"buffer": 0, "byteOffset": self._length, "byteLength": len(payload)})
        self._length += len(self._chunks[-1])
        return len(self.views) - 1

    def add_sparse(self, data: NDArray[Any], *, use: str, bounds: bool = False) -> int:
        """Index of an accessor holding ``data (N, k)`` as a sparse accessor (no buffer view:
        zeros, then only the non-zero rows with their indices), or as a plain one when most
        rows are non-zero (then sparse storage would not be smaller)."""
        arr = np.ascontiguousarray(data)
        rows = np.flatnonzero(np.any(arr != 0, axis=1))
        count, width = arr.shape
        if rows.size * (width * arr.dtype.itemsize + 4) >= arr.nbytes:
            return self.add(arr, use=use, target=ARRAY_BUFFER, bounds=bounds)
        accessor: dict[str, Any] = {
            "componentType": _COMPONENT[arr.dtype],
            "count": int(count),
            "type": _TYPE[width],
        }
        if bounds:
            accessor["min"] = [_number(v, arr.dtype) for v in arr.min(axis=0)]
            accessor["max"] = [_number(v, arr.dtype) for v in arr.max(axis=0)]
        if rows.size:
            index_type = np.uint16 if count <= 65535 else np.uint32
            indices = self._view(
                rows.astype(index_type).astype(np.dtype(index_type).newbyteorder("<")).tobytes()
            )
            values = self._view(arr[rows].astype(arr.dtype.newbyteorder("<")).tobytes())
            accessor["sparse"] = {
                "count": int(rows.size),
                "indices": {
                    "bufferView": indices,
                    "componentType": _COMPONENT[np.dtype(index_type)],
                },
                "values": {"bufferView": values},
            }
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    @property
    def binary(self) -> bytes:
        """The buffer's bytes (a multiple of 4 long)."""
        return b"".join(self._chunks)


def _number(value: Any, dtype: np.dtype[Any]) -> float | int:
    return float(value) if dtype.kind == "f" else int(value)


def float32(values: NDArray[np.float64], name: str) -> NDArray[np.float32]:
    """``values`` as float32; a ValidationError when they overflow it."""
    out = np.asarray(values, dtype=np.float64)
    if np.any(np.abs(out) > np.finfo(np.float32).max):
        raise ValidationError(f"{name}: values overflow float32 (largest {np.abs(out).max():g})")
    return out.astype(np.float32)


def normalized_quats(q: NDArray[np.float64], name: str) -> NDArray[np.float32]:
    """Unit quaternions in float32: normalized in float64, then rounded, except those whose
    float32 rounding is already unit to a few float32 ulps (kept as they are, so float32 data
    read from a glTF file go back unchanged)."""
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ValidationError(f"{name}: a rotation quaternion has zero length")
    raw = q.astype(np.float32)
    unit = np.abs(np.linalg.norm(raw.astype(np.float64), axis=-1, keepdims=True) - 1.0) < _ULPS
    return np.where(unit, raw, (q / norm).astype(np.float32))


def unit_vectors(v: NDArray[np.float64]) -> tuple[NDArray[np.float32], int]:
    """Unit vectors in float32 and the number of zero vectors replaced by +Y."""
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    zero = norm[:, 0] < 1e-12
    safe = np.where(zero[:, None], 1.0, norm)
    out = np.where(zero[:, None], np.array([0.0, 1.0, 0.0]), v / safe)
    return out.astype(np.float32), int(zero.sum())


def normalized_weights(
    joints: NDArray[np.int32], weights: NDArray[np.float64]
) -> tuple[NDArray[np.int32], NDArray[np.float32], int, int]:
    """Skin influences as glTF wants them: ``(joints, weights, unweighted, renormalized)``.

    A joint listed twice in a row gets one slot with the summed weight; unused slots get joint
    0 and weight 0; the width is padded to a multiple of 4; each row is divided by its sum and
    rounded to float32, and the rounding residual goes to the row's largest weight, so the
    float32 row sums to 1 as closely as float32 allows. Rows without weight get weight 1 on
    their first joint (``unweighted`` counts them); ``renormalized`` counts rows whose sum was
    off by more than 1e-3 before.
    """
    j = np.array(joints, dtype=np.int32)
    w = np.clip(np.array(weights, dtype=np.float64), 0.0, None)
    width = -(-j.shape[1] // 4) * 4
    if width != j.shape[1]:
        pad = width - j.shape[1]
        j = np.pad(j, ((0, 0), (0, pad)))
        w = np.pad(w, ((0, 0), (0, pad)))
    for a in range(width):  # merge repeated joints (a loop over slots, not vertices)
        for b in range(a + 1, width):
            same = (j[:, a] == j[:, b]) & (w[:, b] > 0)
            w[same, a] += w[same, b]
            w[same, b] = 0.0
    total = w.sum(axis=1)
    empty = total <= 0.0
    w[empty, 0] = 1.0
    total[empty] = 1.0
    renormalized = int(np.count_nonzero(np.abs(total - 1.0) > 1e-3))
    out = (w / total[:, None]).astype(np.float32)
    rows = np.arange(out.shape[0])
    largest = np.argmax(out, axis=1)
    residual = 1.0 - out.astype(np.float64).sum(axis=1)
    out[rows, largest] = (out[rows, largest].astype(np.float64) + residual).astype(np.float32)
    j[out == 0.0] = 0
    return j, out, int(empty.sum()), renormalized


def glb(document: dict[str, Any], binary: bytes) -> bytes:
    """A GLB container: header, JSON chunk (space-padded), BIN chunk (zero-padded) if any."""
    text = _pad(json.dumps(document, separators=(",", ":"), allow_nan=False).encode(), b" ")
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    if binary:
        data = _pad(binary, b"\0")
        chunks += struct.pack("<II", len(data), 0x004E4942) + data
    return struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks
