"""Compiled skinning: linear blend (positions and normals) and dual quaternions.

One vertex at a time, a block of frames at a time: the palette of the block is laid out with
frames as its last (contiguous) axis, so blending a vertex's influences is a few runs of SIMD
multiply-adds along frames into a small buffer, which is then written to the vertex's row of
each frame of the ``(F, V, 3)`` output. The palette block stays in the core's cache while every
vertex goes through it; parallel drivers split the vertices. Every function takes a vertex
range ``v0:v1`` and flat C-contiguous arrays; ``out`` may be float32 (stored rounded).

Layouts (``F`` frames, ``J`` joints, ``V`` vertices, ``I`` influence slots):

- ``points`` ``(C J 4 k 3,)``: ``[c, j, b, f, a] = palette[c k + f, j, a, b]``, the rows of the
  sparse product of :func:`armatura.skin.lbs._sparse_apply` in chunks of ``k`` frames
  (:func:`point_chunk`), zero past the last frame;
- ``blocks12`` / ``blocks9`` ``(J k F,)``: ``[j, c, f] = palette[f, j, c // 4, c % 4]`` (the
  3x4 part) / ``[j, c, f] = palette[f, j, c // 3, c % 3]`` (the 3x3 part);
- ``dual`` ``(J 8 F,)``: unit dual quaternions (real x y z w, dual x y z w); ``stretch``
  ``(J 9 F,)``: the scale/shear factors of ``scale="split"``.

Sums run in numpy's order (the influence slots in order, each term added to the running
sum), so results agree with the numpy path to rounding.
"""

from __future__ import annotations

import math

import numpy as np

from armatura._kernels._numba import (
    bounds,
    jit,
    jit_inline,
    jit_parallel,
    prange,
    store_fence,
    stream_store,
)

__all__ = [
    "dqs",
    "dqs_parallel",
    "frame_block",
    "lbs_normals",
    "lbs_normals_parallel",
    "lbs_points",
    "lbs_points_batched",
    "lbs_points_batched_parallel",
    "lbs_points_parallel",
    "point_chunk",
    "point_inputs",
    "point_rows",
]


def frame_block(joints: int, rows: int, frames: int) -> int:
    """Frames per block: the block's palette (``joints x rows x block`` doubles) within about
    a quarter of a megabyte of one core's L2 cache, and at most 32 (so that a tile of
    :data:`TILE` doubles covers 32 vertices or more)."""
    return int(max(1, min(frames, 32, (1 << 18) // (8 * rows * max(1, joints)))))


#: doubles in a tile of results (vertices x frames x 3) held in L1 before it is written out,
#: one contiguous run per frame (writing each vertex's frames straight into ``(F, V, 3)``
#: strides the whole output per vertex, which defeats the prefetchers: twice as slow)
TILE = 3072


@jit_inline
def _flush(
    buf: np.ndarray, tile: int, nb: int, nt: int, out: np.ndarray, f0: int, t0: int,
    vertices: int, stream: bool,
) -> None:  # fmt: skip
    """Write a tile ``buf[f, vl, a]`` (``f < nb``, ``vl < nt``) to ``out[f0 + f, t0 + vl, a]``
    (``stream``: by streaming stores, :func:`_flush_rows`)."""
    n3 = 3 * nt
    for f in range(nb):
        src = buf[3 * f * tile : 3 * f * tile + n3]
        o = ((f0 + f) * vertices + t0) * 3
        dst = out[o : o + n3]
        if stream:
            for m in range(n3):
                stream_store(dst, m, src[m])
        else:
            for m in range(n3):
                dst[m] = src[m]


@jit
def point_chunk(frames: int) -> int:
    """Frames per chunk of :func:`lbs_points`' palette: 16, or 8 for batches of 8 frames or
    fewer (a chunk is computed whole, padding included)."""
    return 16 if frames > 8 else 8


@jit
def point_inputs(
    positions: np.ndarray, joints: np.ndarray, weights: np.ndarray, kv: np.ndarray,
    index: np.ndarray,
) -> None:  # fmt: skip
    """:func:`lbs_points`' per-vertex inputs from the rest mesh ``positions (V 3,)`` and the
    ``joints`` / ``weights (V I,)``: ``kv (V W 4,)`` = ``w_vi (p_v, 1)`` and ``index (V W,)``
    = ``j_vi``, the ``W - I`` padding slots (``W`` a multiple of four) weight 0 on joint 0."""
    vertices = positions.size // 3
    slots = joints.size // max(vertices, 1)
    width = index.size // max(vertices, 1)
    for v in range(vertices):
        x, y, z = positions[3 * v], positions[3 * v + 1], positions[3 * v + 2]
        for i in range(width):
            e = v * width + i
            if i < slots:
                w = weights[v * slots + i]
                index[e] = joints[v * slots + i]
                kv[4 * e], kv[4 * e + 1], kv[4 * e + 2], kv[4 * e + 3] = w * x, w * y, w * z, w
            else:
                index[e] = 0
                kv[4 * e], kv[4 * e + 1], kv[4 * e + 2], kv[4 * e + 3] = 0.0, 0.0, 0.0, 0.0


@jit
def point_rows(palette: np.ndarray, frames: int, joints: int, points: np.ndarray) -> None:
    """:func:`lbs_points`' palette rows ``points (C J 4 k 3,)`` (``k`` frames per chunk):
    ``[c, j, b, f, a] = palette[c k + f, j, a, b]``, zero past the last frame, from
    ``palette (F J 4 4,)`` (or one palette ``(J 4 4,)`` for every frame)."""
    per = joints * 16
    given = palette.size // per  # F, or 1: the same palette every frame
    chunk = point_chunk(frames)
    chunks = (frames + chunk - 1) // chunk
    for c in range(chunks):
        for j in range(joints):
            for b in range(4):
                base = ((c * joints + j) * 4 + b) * chunk * 3
                for f in range(chunk):
                    frame = c * chunk + f
                    src = (frame if given > 1 else 0) * per + j * 16 + b
                    for a in range(3):
                        points[base + 3 * f + a] = palette[src + 4 * a] if frame < frames else 0.0


#: vertices per tile of :func:`lbs_points` (a tile of 16-frame rows: 12 KB, so that it and the
#: 37 KB palette chunk of 24 joints share the L1 cache)
POINT_TILE = 32


@jit_inline
def _blend_points(
    kv: np.ndarray, joints: np.ndarray, points: np.ndarray, base: int, row: int,
    v: int, groups: int, dst: np.ndarray,
) -> None:  # fmt: skip
    """``dst[m] = sum_(i, b) kv[v, i, b] points[base + (4 j_vi + b) row + m]`` for
    ``m < row``: one vertex over one chunk (the joint's 4 rows are one run of ``4 row``)."""
    for m in range(row):
        dst[m] = 0.0
    for g in range(groups):
        e = 4 * (v * groups + g)
        k = kv[4 * e : 4 * e + 16]
        # views, so that the loop indexes from 0 (no negative-index wraparound to test per
        # element: that would keep it out of SIMD lanes); one per joint, its 4 rows in a run
        r = base + 4 * row * joints[e]
        a = points[r : r + 4 * row]
        r = base + 4 * row * joints[e + 1]
        b = points[r : r + 4 * row]
        r = base + 4 * row * joints[e + 2]
        c = points[r : r + 4 * row]
        r = base + 4 * row * joints[e + 3]
        d = points[r : r + 4 * row]
        k0, k1, k2, k3, k4, k5, k6, k7 = k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]
        k8, k9, k10, k11 = k[8], k[9], k[10], k[11]
        k12, k13, k14, k15 = k[12], k[13], k[14], k[15]
        r1, r2, r3 = row, 2 * row, 3 * row
        for m in range(row):
            dst[m] = (
                dst[m]
                + k0 * a[m] + k1 * a[r1 + m] + k2 * a[r2 + m] + k3 * a[r3 + m]
                + k4 * b[m] + k5 * b[r1 + m] + k6 * b[r2 + m] + k7 * b[r3 + m]
                + k8 * c[m] + k9 * c[r1 + m] + k10 * c[r2 + m] + k11 * c[r3 + m]
                + k12 * d[m] + k13 * d[r1 + m] + k14 * d[r2 + m] + k15 * d[r3 + m]
            )  # fmt: skip


@jit_inline
def _flush_rows(
    buf: np.ndarray, row: int, nb: int, nt: int, out: np.ndarray, f0: int, t0: int,
    vertices: int, stream: bool,
) -> None:  # fmt: skip
    """Write a tile ``buf[vl, 3 f + a]`` (``row`` doubles per vertex, ``f < nb``, ``vl < nt``)
    to ``out[f0 + f, t0 + vl, a]``. ``stream``: by streaming stores (:func:`stream_store`:
    else each line of the tile's runs of frames is read into the cache before it is written,
    twice the memory traffic); else each vertex as 4 doubles, the fourth overwritten by the
    next vertex's first (one 32-byte move instead of three), the tile's last as 3."""
    for f in range(nb):
        o = ((f0 + f) * vertices + t0) * 3
        dst = out[o : o + 3 * nt]
        src = buf[3 * f : 3 * f + row * nt]
        if stream:
            for vl in range(nt):
                q = vl * row
                stream_store(dst, 3 * vl, src[q])
                stream_store(dst, 3 * vl + 1, src[q + 1])
                stream_store(dst, 3 * vl + 2, src[q + 2])
            continue
        for vl in range(nt - 1):
            q = vl * row
            x, y, z, w = src[q], src[q + 1], src[q + 2], src[q + 3]
            dst[3 * vl], dst[3 * vl + 1], dst[3 * vl + 2], dst[3 * vl + 3] = x, y, z, w
        q = (nt - 1) * row
        dst[3 * nt - 3], dst[3 * nt - 2], dst[3 * nt - 1] = src[q], src[q + 1], src[q + 2]


@jit_inline
def _lbs_points_chunked(
    kv: np.ndarray, joints: np.ndarray, points: np.ndarray, out: np.ndarray,
    frames: int, chunk: int, stream: bool, v0: int, v1: int,
) -> None:  # fmt: skip
    """:func:`lbs_points` with ``chunk`` frames per chunk (a constant where it is inlined, so
    that the loops over a chunk's ``3 chunk`` doubles unroll into whole SIMD registers)."""
    vertices = out.size // (3 * frames)
    groups = joints.size // (4 * vertices)
    chunks = (frames + chunk - 1) // chunk
    row = 3 * chunk
    span = points.size // chunks  # one chunk of the palette: J x 4 rows
    buf = np.empty(row * POINT_TILE)
    for ci in range(chunks):
        f0 = ci * chunk
        nb = min(chunk, frames - f0)
        for t0 in range(v0, v1, POINT_TILE):
            nt = min(POINT_TILE, v1 - t0)
            for vl in range(nt):
                dst = buf[vl * row : (vl + 1) * row]
                _blend_points(kv, joints, points, ci * span, row, t0 + vl, groups, dst)
            _flush_rows(buf, row, nb, nt, out, f0, t0, vertices, stream)
    if stream:
        store_fence()


@jit
def lbs_points(
    kv: np.ndarray, joints: np.ndarray, points: np.ndarray, out: np.ndarray,
    frames: int, stream: bool, v0: int, v1: int,
) -> None:  # fmt: skip
    """Skinned rest positions: ``out[f, v] = sum_(i, b) kv[v, i, b] * palette[f, j_vi, :3, b]``
    with ``kv[v, i] = w_vi (p_v, 1)`` (the sparse product's entries). The slots come in
    groups of four (the caller pads with zero weights): one pass of 16 products per group,
    summed in slot order.

    ``points`` ``(C, J, 4, chunk, 3)``: the palette in chunks of :func:`point_chunk` frames,
    zero past the last frame: ``[c, j, b, f, a] = palette[c chunk + f, j, a, b]``. One chunk
    (``J`` joints x 4 rows of ``3 chunk`` doubles, 37 KB for 24 joints) stays in cache while
    the vertices go through it, each blended into its row of a tile (whole SIMD registers of
    frames, no copy), the tile then written frame by frame (:func:`_flush_rows`; ``stream``:
    by streaming stores, for outputs larger than the caches)."""
    if point_chunk(frames) == 16:
        _lbs_points_chunked(kv, joints, points, out, frames, 16, stream, v0, v1)
    else:
        _lbs_points_chunked(kv, joints, points, out, frames, 8, stream, v0, v1)


@jit_parallel
def lbs_points_parallel(
    kv: np.ndarray, joints: np.ndarray, points: np.ndarray, out: np.ndarray,
    frames: int, stream: bool, parts: int,
) -> None:  # fmt: skip
    vertices = out.size // (3 * frames)
    for c in prange(parts):
        lo, hi = bounds(vertices, parts, c)
        lbs_points(kv, joints, points, out, frames, stream, lo, hi)


@jit_inline
def _blend(
    buf: np.ndarray, rows: int, block: int, nb: int, f0: int, frames: int,
    table: np.ndarray, joints: np.ndarray, weights: np.ndarray, v: int, slots: int,
) -> None:  # fmt: skip
    """``buf[c, f] = sum_i w_vi table[j_vi, c, f0 + f]`` for ``c < rows``, ``f < nb``."""
    for c in range(rows):
        for f in range(nb):
            buf[c * block + f] = 0.0
    for i in range(slots):
        w = weights[v * slots + i]
        j = joints[v * slots + i]
        for c in range(rows):
            base = (j * rows + c) * frames + f0
            src = table[base : base + nb]  # views: loops from 0 vectorize (see lbs_points)
            dst = buf[c * block : c * block + nb]
            for f in range(nb):
                dst[f] = dst[f] + w * src[f]


@jit
def lbs_points_batched(
    positions: np.ndarray, joints: np.ndarray, weights: np.ndarray, blocks12: np.ndarray,
    out: np.ndarray, frames: int, block: int, stream: bool, v0: int, v1: int,
) -> None:  # fmt: skip
    """Skinned positions given per frame (``positions (F V 3,)``, or ``(V 3,)`` for all):
    the blended 3x4 matrix of each vertex and frame applied to its point."""
    vertices = out.size // (3 * frames)
    slots = joints.size // vertices
    per_frame = 3 * vertices if positions.size > 3 * vertices else 0
    tile = max(1, TILE // (3 * block))
    mat = np.empty(12 * block)
    buf = np.empty(3 * block * tile)
    for f0 in range(0, frames, block):
        nb = min(block, frames - f0)
        for t0 in range(v0, v1, tile):
            nt = min(tile, v1 - t0)
            for vl in range(nt):
                v = t0 + vl
                _blend(mat, 12, block, nb, f0, frames, blocks12, joints, weights, v, slots)
                for f in range(nb):
                    q = (f0 + f) * per_frame + 3 * v
                    px, py, pz = positions[q], positions[q + 1], positions[q + 2]
                    o = 3 * (f * tile + vl)
                    for r in range(3):
                        row = 4 * r * block + f
                        buf[o + r] = (
                            mat[row] * px
                            + mat[row + block] * py
                            + mat[row + 2 * block] * pz
                            + mat[row + 3 * block]
                        )
            _flush(buf, tile, nb, nt, out, f0, t0, vertices, stream)
    if stream:
        store_fence()


@jit_parallel
def lbs_points_batched_parallel(
    positions: np.ndarray, joints: np.ndarray, weights: np.ndarray, blocks12: np.ndarray,
    out: np.ndarray, frames: int, block: int, stream: bool, parts: int,
) -> None:  # fmt: skip
    vertices = out.size // (3 * frames)
    for c in prange(parts):
        lo, hi = bounds(vertices, parts, c)
        lbs_points_batched(positions, joints, weights, blocks12, out, frames, block, stream, lo, hi)


@jit_inline
def _cofactor_apply(
    a00: float, a01: float, a02: float, a10: float, a11: float, a12: float,
    a20: float, a21: float, a22: float, x: float, y: float, z: float,
) -> tuple[float, float, float]:  # fmt: skip
    """``sign(det A) cof(A) (x, y, z)`` (:func:`armatura.skin.lbs.cofactor_apply`)."""
    c00, c01, c02 = a11 * a22 - a12 * a21, a12 * a20 - a10 * a22, a10 * a21 - a11 * a20
    c10, c11, c12 = a21 * a02 - a22 * a01, a22 * a00 - a20 * a02, a20 * a01 - a21 * a00
    c20, c21, c22 = a01 * a12 - a02 * a11, a02 * a10 - a00 * a12, a00 * a11 - a01 * a10
    sign = -1.0 if a00 * c00 + a01 * c01 + a02 * c02 < 0.0 else 1.0
    return (
        sign * (c00 * x + c01 * y + c02 * z),
        sign * (c10 * x + c11 * y + c12 * z),
        sign * (c20 * x + c21 * y + c22 * z),
    )


@jit_inline
def _unit(x: float, y: float, z: float) -> tuple[float, float, float]:
    """Unit vector; zero stays zero (:func:`armatura.skin._inputs.normalized`)."""
    length = math.sqrt(x * x + y * y + z * z)
    inv = 1.0 / length if length > 0.0 else 0.0
    return x * inv, y * inv, z * inv


@jit
def lbs_normals(
    normals: np.ndarray, joints: np.ndarray, weights: np.ndarray, blocks9: np.ndarray,
    out: np.ndarray, frames: int, block: int, stream: bool, v0: int, v1: int,
) -> None:  # fmt: skip
    """Skinned normals: the inverse transpose of each blended 3x3 (``sign(det) cof``) applied
    to the normal (``(V 3,)`` rest or ``(F V 3,)`` per frame), renormalized."""
    vertices = out.size // (3 * frames)
    slots = joints.size // vertices
    per_frame = 3 * vertices if normals.size > 3 * vertices else 0
    tile = max(1, TILE // (3 * block))
    mat = np.empty(9 * block)
    buf = np.empty(3 * block * tile)
    for f0 in range(0, frames, block):
        nb = min(block, frames - f0)
        for t0 in range(v0, v1, tile):
            nt = min(tile, v1 - t0)
            for vl in range(nt):
                v = t0 + vl
                _blend(mat, 9, block, nb, f0, frames, blocks9, joints, weights, v, slots)
                for f in range(nb):
                    q = (f0 + f) * per_frame + 3 * v
                    x, y, z = _cofactor_apply(
                        mat[f], mat[block + f], mat[2 * block + f],
                        mat[3 * block + f], mat[4 * block + f], mat[5 * block + f],
                        mat[6 * block + f], mat[7 * block + f], mat[8 * block + f],
                        normals[q], normals[q + 1], normals[q + 2],
                    )  # fmt: skip
                    o = 3 * (f * tile + vl)
                    buf[o], buf[o + 1], buf[o + 2] = _unit(x, y, z)
            _flush(buf, tile, nb, nt, out, f0, t0, vertices, stream)
    if stream:
        store_fence()


@jit_parallel
def lbs_normals_parallel(
    normals: np.ndarray, joints: np.ndarray, weights: np.ndarray, blocks9: np.ndarray,
    out: np.ndarray, frames: int, block: int, stream: bool, parts: int,
) -> None:  # fmt: skip
    vertices = out.size // (3 * frames)
    for c in prange(parts):
        lo, hi = bounds(vertices, parts, c)
        lbs_normals(normals, joints, weights, blocks9, out, frames, block, stream, lo, hi)


@jit_inline
def _rotate(
    x: float, y: float, z: float, s: float, vx: float, vy: float, vz: float
) -> tuple[float, float, float]:
    """``v + 2 q_v x (q_v x v + s v)`` (:func:`armatura.skin.dqs._rotate`)."""
    ux = y * vz - z * vy + s * vx
    uy = z * vx - x * vz + s * vy
    uz = x * vy - y * vx + s * vz
    return (
        vx + 2.0 * (y * uz - z * uy),
        vy + 2.0 * (z * ux - x * uz),
        vz + 2.0 * (x * uy - y * ux),
    )


@jit
def dqs(
    dual: np.ndarray, stretch: np.ndarray, joints: np.ndarray, weights: np.ndarray,
    pivot: np.ndarray, positions: np.ndarray, normals: np.ndarray,
    out: np.ndarray, out_normals: np.ndarray, frames: int, block: int, stream: bool,
    v0: int, v1: int,
) -> None:  # fmt: skip
    """Dual-quaternion skinning (:func:`armatura.skin.skin_dqs`): blend, flip the influences
    antipodal to the vertex's pivot joint, normalize, apply (after the blended ``stretch``
    when it is not empty); normals when ``normals`` is not empty."""
    vertices = out.size // (3 * frames)
    slots = joints.size // vertices
    with_normals = normals.size > 0
    per_frame = 3 * vertices if positions.size > 3 * vertices else 0
    normal_frame = 3 * vertices if normals.size > 3 * vertices else 0
    tile = max(1, TILE // (3 * block))
    b = np.empty(8 * block)
    st = np.empty(9 * block)
    buf = np.empty(3 * block * tile)
    nbuf = np.empty(3 * block * tile if with_normals else 0)
    for f0 in range(0, frames, block):
        nb = min(block, frames - f0)
        for t0 in range(v0, v1, tile):
            nt = min(tile, v1 - t0)
            for vl in range(nt):
                v = t0 + vl
                _dqs_vertex(
                    dual, stretch, joints, weights, pivot[v], positions, normals, per_frame,
                    normal_frame, b, st, buf, nbuf, tile, vl, v, slots, block, nb, f0, frames,
                )  # fmt: skip
            _flush(buf, tile, nb, nt, out, f0, t0, vertices, stream)
            if with_normals:
                _flush(nbuf, tile, nb, nt, out_normals, f0, t0, vertices, stream)
    if stream:
        store_fence()


@jit_inline
def _dqs_vertex(
    dual: np.ndarray, stretch: np.ndarray, joints: np.ndarray, weights: np.ndarray,
    jp: int, positions: np.ndarray, normals: np.ndarray, per_frame: int, normal_frame: int,
    b: np.ndarray, st: np.ndarray, buf: np.ndarray, nbuf: np.ndarray,
    tile: int, vl: int, v: int, slots: int, block: int, nb: int, f0: int, frames: int,
) -> None:  # fmt: skip
    """One vertex of :func:`dqs` over the frames ``f0:f0 + nb``, into tile row ``vl``."""
    split = stretch.size > 0
    with_normals = normals.size > 0
    _blend(b, 8, block, nb, f0, frames, dual, joints, weights, v, slots)
    for i in range(slots):  # numpy's _fix_antipodes: subtract twice where antipodal
        w = weights[v * slots + i]
        j = joints[v * slots + i]
        if not (w > 0.0) or j == jp:
            continue
        own = dual[j * 8 * frames : (j + 1) * 8 * frames]  # views: loops index from 0
        pivot = dual[jp * 8 * frames : (jp + 1) * 8 * frames]
        twice = 2.0 * w
        for f in range(nb):
            g = f0 + f
            d = (
                own[g] * pivot[g]
                + own[frames + g] * pivot[frames + g]
                + own[2 * frames + g] * pivot[2 * frames + g]
                + own[3 * frames + g] * pivot[3 * frames + g]
            )
            if d < 0.0:
                for c in range(8):
                    b[c * block + f] = b[c * block + f] - twice * own[c * frames + g]
    if split:
        _blend(st, 9, block, nb, f0, frames, stretch, joints, weights, v, slots)
    for f in range(nb):
        b0, b1, b2, b3 = b[f], b[block + f], b[2 * block + f], b[3 * block + f]
        length = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
        x, y, z, s = b0 / length, b1 / length, b2 / length, b3 / length
        ex, ey = b[4 * block + f] / length, b[5 * block + f] / length
        ez, es = b[6 * block + f] / length, b[7 * block + f] / length
        q = (f0 + f) * per_frame + 3 * v
        px, py, pz = positions[q], positions[q + 1], positions[q + 2]
        s0, s1, s2, s3, s4, s5, s6, s7, s8 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
        if split:
            s0, s1, s2 = st[f], st[block + f], st[2 * block + f]
            s3, s4, s5 = st[3 * block + f], st[4 * block + f], st[5 * block + f]
            s6, s7, s8 = st[6 * block + f], st[7 * block + f], st[8 * block + f]
            px, py, pz = (
                s0 * px + s1 * py + s2 * pz,
                s3 * px + s4 * py + s5 * pz,
                s6 * px + s7 * py + s8 * pz,
            )
        rx, ry, rz = _rotate(x, y, z, s, px, py, pz)
        o = 3 * (f * tile + vl)
        buf[o] = rx + 2.0 * (s * ex - es * x + y * ez - z * ey)
        buf[o + 1] = ry + 2.0 * (s * ey - es * y + z * ex - x * ez)
        buf[o + 2] = rz + 2.0 * (s * ez - es * z + x * ey - y * ex)
        if not with_normals:
            continue
        n = (f0 + f) * normal_frame + 3 * v
        nx, ny, nz = normals[n], normals[n + 1], normals[n + 2]
        if split:
            nx, ny, nz = _cofactor_apply(s0, s1, s2, s3, s4, s5, s6, s7, s8, nx, ny, nz)
        nx, ny, nz = _rotate(x, y, z, s, nx, ny, nz)
        nbuf[o], nbuf[o + 1], nbuf[o + 2] = _unit(nx, ny, nz)


@jit_parallel
def dqs_parallel(
    dual: np.ndarray, stretch: np.ndarray, joints: np.ndarray, weights: np.ndarray,
    pivot: np.ndarray, positions: np.ndarray, normals: np.ndarray,
    out: np.ndarray, out_normals: np.ndarray, frames: int, block: int, stream: bool, parts: int,
) -> None:  # fmt: skip
    vertices = out.size // (3 * frames)
    for c in prange(parts):
        lo, hi = bounds(vertices, parts, c)
        dqs(
            dual, stretch, joints, weights, pivot, positions, normals,
            out, out_normals, frames, block, stream, lo, hi,
        )  # fmt: skip
