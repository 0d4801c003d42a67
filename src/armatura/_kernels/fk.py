"""Compiled forward kinematics: :func:`armatura.skeleton.local_to_model` over whole clips,
:func:`~armatura.skeleton.model_rotations` and :func:`~armatura.skeleton.chain_to_model`.

Frames are independent, so the parallel drivers give each thread a contiguous run of frames;
within a frame the joints go in order (a parent before its children). Arrays are flat and
C-contiguous: ``rotation (N J 4,)``, ``translation (N J 3,)``, ``out (N J 16,)``. The
arithmetic is numpy's (``skeleton.fk._rotation_soa`` and ``_fk_block``), in the same order.
"""

from __future__ import annotations

import numpy as np

from armatura._kernels._numba import bounds, jit, jit_parallel, prange, store_fence, stream_store
from armatura._kernels.rotations import _product, _rotated

__all__ = [
    "chain_to_model",
    "chain_to_model_parallel",
    "local_to_model",
    "local_to_model_parallel",
    "model_rotations",
    "model_rotations_parallel",
]


@jit
def local_to_model(
    parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray, scale: np.ndarray,
    out: np.ndarray, stream: bool,
) -> None:  # fmt: skip
    """``model[j] = model[parent[j]] @ T[j] @ R[j] @ S[j]``; ``scale`` empty for unit scale.
    Each frame's top three rows are composed in a small buffer (a parent's rows are read
    from there), then written out with the constant bottom row; ``stream``: by streaming
    stores (:func:`~armatura._kernels._numba.stream_store`)."""
    joints = parents.size
    frames = out.size // (16 * joints)
    scaled = scale.size > 0
    buf = np.empty(12 * joints)
    for f in range(frames):
        for j in range(joints):
            r = 4 * (f * joints + j)
            x, y, z, w = rotation[r], rotation[r + 1], rotation[r + 2], rotation[r + 3]
            x2, y2, z2 = x + x, y + y, z + z
            xx, yy, zz = x * x2, y * y2, z * z2
            xy, xz, yz = x * y2, x * z2, y * z2
            wx, wy, wz = w * x2, w * y2, w * z2
            l00, l01, l02 = 1.0 - (yy + zz), xy - wz, xz + wy
            l10, l11, l12 = xy + wz, 1.0 - (xx + zz), yz - wx
            l20, l21, l22 = xz - wy, yz + wx, 1.0 - (xx + yy)
            if scaled:
                s = 3 * (f * joints + j)
                sx, sy, sz = scale[s], scale[s + 1], scale[s + 2]
                l00, l01, l02 = l00 * sx, l01 * sy, l02 * sz
                l10, l11, l12 = l10 * sx, l11 * sy, l12 * sz
                l20, l21, l22 = l20 * sx, l21 * sy, l22 * sz
            t = 3 * (f * joints + j)
            l03, l13, l23 = translation[t], translation[t + 1], translation[t + 2]
            o = 12 * j
            p = parents[j]
            if p < 0:
                buf[o], buf[o + 1], buf[o + 2], buf[o + 3] = l00, l01, l02, l03
                buf[o + 4], buf[o + 5], buf[o + 6], buf[o + 7] = l10, l11, l12, l13
                buf[o + 8], buf[o + 9], buf[o + 10], buf[o + 11] = l20, l21, l22, l23
            else:
                q = 12 * p
                for row in range(3):
                    e = q + 4 * row
                    a0, a1, a2, a3 = buf[e], buf[e + 1], buf[e + 2], buf[e + 3]
                    buf[o + 4 * row] = a0 * l00 + a1 * l10 + a2 * l20
                    buf[o + 4 * row + 1] = a0 * l01 + a1 * l11 + a2 * l21
                    buf[o + 4 * row + 2] = a0 * l02 + a1 * l12 + a2 * l22
                    buf[o + 4 * row + 3] = a0 * l03 + a1 * l13 + a2 * l23 + a3
        base = 16 * f * joints
        if stream:
            for j in range(joints):
                o, b = base + 16 * j, 12 * j
                for k in range(12):
                    stream_store(out, o + k, buf[b + k])
                stream_store(out, o + 12, 0.0)
                stream_store(out, o + 13, 0.0)
                stream_store(out, o + 14, 0.0)
                stream_store(out, o + 15, 1.0)
        else:
            for j in range(joints):
                o, b = base + 16 * j, 12 * j
                for k in range(12):
                    out[o + k] = buf[b + k]
                out[o + 12], out[o + 13], out[o + 14], out[o + 15] = 0.0, 0.0, 0.0, 1.0
    if stream:
        store_fence()


@jit_parallel
def local_to_model_parallel(
    parents: np.ndarray, rotation: np.ndarray, translation: np.ndarray, scale: np.ndarray,
    out: np.ndarray, stream: bool, parts: int,
) -> None:  # fmt: skip
    joints = parents.size
    n = out.size // (16 * joints)
    for c in prange(parts):
        lo, hi = bounds(n, parts, c)
        part_scale = scale[3 * joints * lo : 3 * joints * hi] if scale.size > 0 else scale
        local_to_model(
            parents,
            rotation[4 * joints * lo : 4 * joints * hi],
            translation[3 * joints * lo : 3 * joints * hi],
            part_scale,
            out[16 * joints * lo : 16 * joints * hi],
            stream,
        )


@jit
def model_rotations(parents: np.ndarray, rotation: np.ndarray, out: np.ndarray) -> None:
    """``model[j] = model[parent[j]] * rotation[j]`` (Hamilton product, numpy's order)."""
    joints = parents.size
    frames = out.size // (4 * joints)
    for f in range(frames):
        for j in range(joints):
            r = 4 * (f * joints + j)
            bx, by, bz, bw = rotation[r], rotation[r + 1], rotation[r + 2], rotation[r + 3]
            p = parents[j]
            if p < 0:
                out[r], out[r + 1], out[r + 2], out[r + 3] = bx, by, bz, bw
                continue
            q = 4 * (f * joints + p)
            ax, ay, az, aw = out[q], out[q + 1], out[q + 2], out[q + 3]
            out[r], out[r + 1], out[r + 2], out[r + 3] = _product(ax, ay, az, aw, bx, by, bz, bw)


@jit_parallel
def model_rotations_parallel(
    parents: np.ndarray, rotation: np.ndarray, out: np.ndarray, parts: int
) -> None:
    joints = parents.size
    n = out.size // (4 * joints)
    for c in prange(parts):
        lo, hi = bounds(n, parts, c)
        model_rotations(
            parents,
            rotation[4 * joints * lo : 4 * joints * hi],
            out[4 * joints * lo : 4 * joints * hi],
        )


@jit
def chain_to_model(
    parents: np.ndarray, rotation: np.ndarray, offsets: np.ndarray,
    root_rotation: np.ndarray, root_position: np.ndarray,
    out_rotation: np.ndarray, out_position: np.ndarray,
) -> None:  # fmt: skip
    """:func:`armatura.skeleton.chain_to_model` on ``(N K .)`` flat rows; ``root_rotation`` /
    ``root_position`` empty when not given."""
    joints = parents.size
    frames = out_rotation.size // (4 * joints)
    has_rr = root_rotation.size > 0
    has_rp = root_position.size > 0
    for f in range(frames):
        for k in range(joints):
            r = 4 * (f * joints + k)
            o = 3 * (f * joints + k)
            bx, by, bz, bw = rotation[r], rotation[r + 1], rotation[r + 2], rotation[r + 3]
            vx, vy, vz = offsets[o], offsets[o + 1], offsets[o + 2]
            p = parents[k]
            if p < 0 and not has_rr:
                out_rotation[r], out_rotation[r + 1] = bx, by
                out_rotation[r + 2], out_rotation[r + 3] = bz, bw
                if has_rp:
                    vx, vy, vz = root_position[o], root_position[o + 1], root_position[o + 2]
                out_position[o], out_position[o + 1], out_position[o + 2] = vx, vy, vz
                continue
            if p < 0:
                rr = root_rotation
                ax, ay, az, aw = rr[r], rr[r + 1], rr[r + 2], rr[r + 3]
                px, py, pz = 0.0, 0.0, 0.0
            else:
                q = 4 * (f * joints + p)
                qr = out_rotation
                ax, ay, az, aw = qr[q], qr[q + 1], qr[q + 2], qr[q + 3]
                s = 3 * (f * joints + p)
                px, py, pz = out_position[s], out_position[s + 1], out_position[s + 2]
            qr = out_rotation
            qr[r], qr[r + 1], qr[r + 2], qr[r + 3] = _product(ax, ay, az, aw, bx, by, bz, bw)
            if p < 0 and has_rp:
                out_position[o] = root_position[o]
                out_position[o + 1] = root_position[o + 1]
                out_position[o + 2] = root_position[o + 2]
                continue
            # rotate(parent rotation, offset), numpy's formula; the root's frame sits at 0
            rx, ry, rz = _rotated(ax, ay, az, aw, vx, vy, vz)
            if p < 0:
                out_position[o], out_position[o + 1], out_position[o + 2] = rx, ry, rz
            else:
                out_position[o] = px + rx
                out_position[o + 1] = py + ry
                out_position[o + 2] = pz + rz


@jit_parallel
def chain_to_model_parallel(
    parents: np.ndarray, rotation: np.ndarray, offsets: np.ndarray,
    root_rotation: np.ndarray, root_position: np.ndarray,
    out_rotation: np.ndarray, out_position: np.ndarray, parts: int,
) -> None:  # fmt: skip
    k = parents.size
    n = out_rotation.size // (4 * k)
    for c in prange(parts):
        lo, hi = bounds(n, parts, c)
        rr = root_rotation[4 * k * lo : 4 * k * hi] if root_rotation.size > 0 else root_rotation
        rp = root_position[3 * k * lo : 3 * k * hi] if root_position.size > 0 else root_position
        chain_to_model(
            parents,
            rotation[4 * k * lo : 4 * k * hi],
            offsets[3 * k * lo : 3 * k * hi],
            rr,
            rp,
            out_rotation[4 * k * lo : 4 * k * hi],
            out_position[3 * k * lo : 3 * k * hi],
        )
