"""glTF accessors to numpy arrays: component types, normalized integers, strides, sparse.

Sizes come first: an accessor's ``count``, type and stride are checked against the bytes of
its buffer view before anything is read, so an untrusted count never allocates. Then the
elements are read with :func:`numpy.ndarray` over the buffer (``byteOffset`` of view and
accessor, ``byteStride`` for interleaved data, the column padding of small matrices), sparse
substitutions are applied, normalized integers become floats by the specification's formulas
(``max(c / 127, -1)`` for BYTE, ``c / 255`` for UNSIGNED_BYTE, ...), and float data are checked
for NaN and infinity.

Results: float64 for FLOAT and normalized accessors, int64 for plain integers; ``SCALAR`` as
``(count,)``, ``VECn`` as ``(count, n)``, ``MATn`` as ``(count, n, n)`` matrices (``m[r, c]``,
from glTF's column-major storage).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armatura.io.gltf.buffers import BufferView
from armatura.io.gltf.document import Ref

__all__ = [
    "FLOAT",
    "FLOAT_OR_NORMALIZED",
    "FLOAT_OR_NORMALIZED_UNSIGNED",
    "INDEX",
    "UNSIGNED",
    "AccessorInfo",
    "Accessors",
    "Kind",
]

#: componentType -> (numpy dtype, name)
COMPONENTS: dict[int, tuple[str, str]] = {
    5120: ("<i1", "BYTE"),
    5121: ("<u1", "UNSIGNED_BYTE"),
    5122: ("<i2", "SHORT"),
    5123: ("<u2", "UNSIGNED_SHORT"),
    5125: ("<u4", "UNSIGNED_INT"),
    5126: ("<f4", "FLOAT"),
}
TYPES: dict[str, tuple[int, ...]] = {
    "SCALAR": (),
    "VEC2": (2,),
    "VEC3": (3,),
    "VEC4": (4,),
    "MAT2": (2, 2),
    "MAT3": (3, 3),
    "MAT4": (4, 4),
}
#: the divisor of each normalized integer type, and whether it is signed
NORMALIZE: dict[int, tuple[float, bool]] = {
    5120: (127.0, True),
    5121: (255.0, False),
    5122: (32767.0, True),
    5123: (65535.0, False),
}
#: an accessor without a bufferView is zeros of ``count`` elements: bounded, not trusted
MAX_VIRTUAL_BYTES = 1 << 28

Kind = frozenset[tuple[int, bool]]
FLOAT: Kind = frozenset({(5126, False)})
UNSIGNED: Kind = frozenset({(5121, False), (5123, False)})
INDEX: Kind = frozenset({(5121, False), (5123, False), (5125, False)})
FLOAT_OR_NORMALIZED: Kind = FLOAT | frozenset((c, True) for c in NORMALIZE)
FLOAT_OR_NORMALIZED_UNSIGNED: Kind = FLOAT | frozenset({(5121, True), (5123, True)})


def _kind_name(component: int, normalized: bool) -> str:
    return ("normalized " if normalized else "") + COMPONENTS[component][1]


@dataclass(frozen=True, slots=True)
class AccessorInfo:
    """The checked header of an accessor."""

    count: int
    type: str
    component: int
    normalized: bool


class Accessors:
    """The accessors of one document, read on demand (each once per read call)."""

    def __init__(self, doc: Ref, views: list[BufferView]) -> None:
        self.views = views
        self.refs = doc.objects("accessors")
        self._read: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.refs)

    def info(self, index: int) -> AccessorInfo:
        ref = self.refs[index]
        component = ref.integer("componentType", required=True)
        if component not in COMPONENTS:
            raise ref.error(
                f"componentType {component} is not one of {', '.join(map(str, COMPONENTS))}",
                "componentType",
            )
        kind = ref.string("type", required=True)
        if kind not in TYPES:
            raise ref.error(f"type {kind!r} is not one of {', '.join(TYPES)}", "type")
        count = ref.integer("count", required=True, minimum=1)
        normalized = ref.boolean("normalized", default=False)
        if normalized and component not in NORMALIZE:
            raise ref.error(f"normalized is true for {COMPONENTS[component][1]}", "normalized")
        assert count is not None and kind is not None
        return AccessorInfo(count, kind, component, normalized)

    def read(
        self, index: int, use: Ref, key: str | int, *, types: tuple[str, ...], kinds: Kind
    ) -> np.ndarray:
        """Accessor ``index`` as an array, used at ``use/key`` as one of ``types`` / ``kinds``."""
        info = self.info(index)
        if info.type not in types or (info.component, info.normalized) not in kinds:
            allowed = " or ".join(sorted({_kind_name(*k) for k in kinds}))
            raise use.error(
                f"accessor {index} is {_kind_name(info.component, info.normalized)} "
                f"{info.type}, expected {allowed} {' or '.join(types)}",
                key,
            )
        if index not in self._read:
            self._read[index] = self._decode(index, info)
        return self._read[index]

    # ------------------------------------------------------------------------------ layout

    @staticmethod
    def _layout(info: AccessorInfo) -> tuple[tuple[int, ...], tuple[int, ...], int]:
        """``(element shape, element strides, element bytes)``; matrix columns are padded to
        4-byte boundaries, as the specification lays out MAT2 / MAT3 of small components."""
        size = np.dtype(COMPONENTS[info.component][0]).itemsize
        shape = TYPES[info.type]
        if len(shape) == 2:
            n = shape[0]
            column = -(-n * size // 4) * 4
            return (n, n), (column, size), n * column  # (column, row)
        if shape:
            return shape, (size,), shape[0] * size
        return (), (), size

    def _elements(
        self, ref: Ref, info: AccessorInfo, view_index: int, offset: int, count: int
    ) -> np.ndarray:
        """``count`` elements from buffer view ``view_index`` at ``offset``, bounds-checked."""
        view = self.views[view_index]
        shape, strides, element = self._layout(info)
        stride = view.stride or element
        if stride < element:
            raise ref.error(
                f"byteStride {stride} of bufferView {view_index} is smaller than one "
                f"{info.type} element ({element} bytes)"
            )
        needed = offset + stride * (count - 1) + element
        if needed > len(view.data):
            raise ref.error(
                f"{count} elements of {element} bytes (stride {stride}) at byteOffset "
                f"{offset} need {needed} bytes, bufferView {view_index} has {len(view.data)}"
            )
        arr = np.ndarray(
            (count, *shape),
            dtype=COMPONENTS[info.component][0],
            buffer=view.data,
            offset=offset,
            strides=(stride, *strides),
        )
        return np.array(arr)  # a copy: no view into the file's bytes survives

    def _decode(self, index: int, info: AccessorInfo) -> np.ndarray:
        ref = self.refs[index]
        view = ref.index("bufferView", len(self.views), "bufferViews")
        if view is None:
            shape, _, element = self._layout(info)
            if info.count * element > MAX_VIRTUAL_BYTES:
                raise ref.error(
                    f"count {info.count} has no bufferView behind it and exceeds "
                    f"{MAX_VIRTUAL_BYTES} bytes"
                )
            raw = np.zeros((info.count, *shape), dtype=COMPONENTS[info.component][0])
        else:
            offset = ref.integer("byteOffset", default=0)
            assert offset is not None
            raw = self._elements(ref, info, view, offset, info.count)
        if info.component == 5126:
            _check_finite(ref, raw)
        if ref.has("sparse"):
            self._sparse(ref, info, raw)
        out = _convert(info, raw)
        if len(TYPES[info.type]) == 2:
            out = np.swapaxes(out, -1, -2)  # stored column by column
        out.setflags(write=False)
        return out

    def _sparse(self, ref: Ref, info: AccessorInfo, raw: np.ndarray) -> None:
        sparse = ref.obj("sparse", required=True)
        assert sparse is not None
        count = sparse.integer("count", required=True, minimum=1)
        assert count is not None
        if count > info.count:
            raise sparse.error(f"count {count} exceeds the accessor's count {info.count}", "count")
        ind = sparse.obj("indices", required=True)
        val = sparse.obj("values", required=True)
        assert ind is not None and val is not None
        component = ind.integer("componentType", required=True)
        if component not in (5121, 5123, 5125):
            raise ind.error(
                f"componentType {component} is not an unsigned integer type (5121, 5123, 5125)",
                "componentType",
            )
        assert component is not None
        index_info = AccessorInfo(count, "SCALAR", component, False)
        ind_view = ind.index("bufferView", len(self.views), "bufferViews", required=True)
        val_view = val.index("bufferView", len(self.views), "bufferViews", required=True)
        assert ind_view is not None and val_view is not None
        for sub, view in ((ind, ind_view), (val, val_view)):
            if self.views[view].stride is not None:
                raise sub.error(f"bufferView {view} of sparse data must not have a byteStride")
        positions = self._elements(
            ind, index_info, ind_view, ind.integer("byteOffset", default=0) or 0, count
        ).astype(np.int64)
        step = np.diff(positions)
        if np.any(step <= 0):
            k = int(np.flatnonzero(step <= 0)[0]) + 1
            raise ind.error(
                f"index {k} ({int(positions[k])}) is not greater than index {k - 1} "
                f"({int(positions[k - 1])}): sparse indices must increase strictly"
            )
        if positions[-1] >= info.count:
            raise ind.error(
                f"index {count - 1} ({int(positions[-1])}) is out of range for the accessor's "
                f"count {info.count}"
            )
        values = self._elements(
            val, info, val_view, val.integer("byteOffset", default=0) or 0, count
        )
        if info.component == 5126:
            _check_finite(val, values)
        raw[positions] = values


def _check_finite(ref: Ref, raw: np.ndarray) -> None:
    bad = ~np.isfinite(raw.reshape(raw.shape[0], -1))
    if np.any(bad):
        k = int(np.flatnonzero(bad.any(axis=1))[0])
        value = raw.reshape(raw.shape[0], -1)[k][bad[k]][0]
        raise ref.error(f"element {k} holds {value}, expected finite numbers")


def _convert(info: AccessorInfo, raw: np.ndarray) -> np.ndarray:
    if info.component == 5126:
        return raw.astype(np.float64)
    if info.normalized:
        divisor, signed = NORMALIZE[info.component]
        out = raw.astype(np.float64) / divisor
        return np.maximum(out, -1.0) if signed else out
    return raw.astype(np.int64)
