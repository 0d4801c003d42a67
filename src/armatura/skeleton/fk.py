"""Forward kinematics: local TRS poses to model-space matrices, and back; the only one.

``local_to_model`` loops over joints only; every frame of a clip goes through in one call.
The quaternion forms are for code that needs model rotations or a chain's frames without
matrices (the IK solvers, the VR avatar): :func:`model_rotations` (the rotation part of
``local_to_model``, scale-free), :func:`chain_to_model` (a chain of joints below given root
frames, from local rotations and offsets) and :func:`joint_to_model` (one step of either).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

import armatura._kernels as _kernels
from armatura._checks import Float, as_float, broadcast, check_out
from armatura.errors import ValidationError
from armatura.math import quat, transform
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = [
    "chain_to_model",
    "joint_to_model",
    "local_to_model",
    "model_positions",
    "model_rotations",
    "model_to_local",
]


def _rotation_soa(q: Float, out: Float) -> None:
    """Write the rotation matrices of quaternions ``q (4, N)`` into ``out[:, :3] (3, 3+, N)``."""
    x, y, z, w = q
    x2, y2, z2 = x + x, y + y, z + z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    out[0, 0] = 1.0 - (yy + zz)
    out[0, 1] = xy - wz
    out[0, 2] = xz + wy
    out[1, 0] = xy + wz
    out[1, 1] = 1.0 - (xx + zz)
    out[1, 2] = yz - wx
    out[2, 0] = xz - wy
    out[2, 1] = yz + wx
    out[2, 2] = 1.0 - (xx + yy)


#: frames per block: the structure-of-arrays working set of a block stays in the L2 cache
BLOCK = 2048


def _fk_block(
    parents: np.ndarray,
    rotation: Float,
    translation: Float,
    scale: Float | None,
    out: Float,
) -> None:
    """FK of one block of frames: ``rotation (n, J, 4)`` ... into ``out (n, J, 4, 4)``."""
    n, j_count = rotation.shape[:2]

    def soa(a: Float) -> Float:  # (n, J, k) -> (J, k, n), contiguous
        return np.ascontiguousarray(np.moveaxis(a, 0, -1))

    rot = soa(rotation)
    trans = soa(translation)
    scl = None if scale is None else soa(scale)
    model = np.empty((j_count, 3, 4, n))
    local = np.empty((3, 4, n))
    for j in range(j_count):
        _rotation_soa(rot[j], local)
        if scl is not None:
            local[:, :3] *= scl[j][None]
        local[:, 3] = trans[j]
        p = parents[j]
        dst = model[j]
        if p < 0:
            dst[...] = local
        else:
            par = model[p]
            np.multiply(par[:, 0, None], local[None, 0], out=dst)
            dst += par[:, 1, None] * local[None, 1]
            dst += par[:, 2, None] * local[None, 2]
            dst[:, 3] += par[:, 3]
    out[..., :3, :] = np.moveaxis(model, -1, 0)
    out[..., 3, :3] = 0.0
    out[..., 3, 3] = 1.0


def local_to_model(
    skeleton: Skeleton, pose: Pose | None = None, *, out: np.ndarray | None = None
) -> Float:
    """Model-space matrices ``(..., J, 4, 4)`` of every joint of ``pose`` (default: rest).

    ``model[j] = model[parent[j]] @ T[j] @ R[j] @ S[j]``. The loop runs over joints; frames
    (any batch shape) are the last axis of a structure-of-arrays layout, so each step is a
    handful of contiguous array operations, done in cache-sized blocks of frames.

    ``out``: a float64 C-contiguous array of the result's shape to write into (returned): a
    loop over clips reuses one buffer instead of fresh memory per call (past 32 MiB each
    fresh result is memory the system maps and clears anew).
    """
    pose = skeleton.rest if pose is None else pose
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    j_count = len(skeleton)
    if pose.joint_count != j_count:
        raise ValidationError(
            f"pose: expected {j_count} joints (the skeleton's), got {pose.joint_count}"
        )
    batch = pose.shape
    n = int(np.prod(batch, dtype=np.int64))
    rotation = pose.rotation.reshape(n, j_count, 4)
    translation = pose.translation.reshape(n, j_count, 3)
    scale = None if np.all(pose.scale == 1.0) else pose.scale.reshape(n, j_count, 3)
    if out is None:
        result = np.empty((n, j_count, 4, 4))
    else:
        arrays = (pose.rotation, pose.translation, pose.scale)
        check_out(out, (*batch, j_count, 4, 4), np.float64, arrays, "the pose (it overlaps it)")
        result = out.reshape(n, j_count, 4, 4)
    if not _compiled(skeleton.parents, n, rotation, translation, scale, result, out is None):
        for start in range(0, n, BLOCK):  # blocks of frames, not a loop per frame
            stop = start + BLOCK
            _fk_block(
                skeleton.parents,
                rotation[start:stop],
                translation[start:stop],
                None if scale is None else scale[start:stop],
                result[start:stop],
            )
    return result.reshape(*batch, j_count, 4, 4) if out is None else out


def _compiled(
    parents: np.ndarray,
    n: int,
    rotation: Float,
    translation: Float,
    scale: Float | None,
    out: Float,
    fresh: bool,
) -> bool:
    """:func:`local_to_model` by the compiled kernel into ``out`` (``fresh``: just allocated
    here); False for the numpy path."""
    work = n * len(parents)
    if (family := _kernels.load("fk", work)) is None:
        return False
    scl = np.empty(0) if scale is None else _kernels.flat(scale)
    par = _kernels.flat(parents, np.int32)
    flats = (_kernels.flat(rotation), _kernels.flat(translation), scl, out.reshape(-1))
    stream = _kernels.streaming(out.nbytes)
    _kernels.run(family, "local_to_model", work, par, *flats, stream,
                 fresh=(out,) if fresh else ())  # fmt: skip
    return True


def model_positions(skeleton: Skeleton, pose: Pose | None = None) -> Float:
    """Model-space joint positions ``(..., J, 3)``."""
    return local_to_model(skeleton, pose)[..., :3, 3]


def model_to_local(skeleton: Skeleton, model: Float) -> Pose:
    """Inverse of :func:`local_to_model`: model matrices ``(..., J, 4, 4)`` to a local Pose.

    Each local transform is ``inverse(model[parent]) @ model[joint]``, decomposed into TRS
    (no shear; a negative determinant shows as a negative x scale).
    """
    m = as_float(model, "model", (4, 4))
    if m.ndim < 3 or m.shape[-3] != len(skeleton):
        raise ValidationError(f"model: expected shape (..., {len(skeleton)}, 4, 4), got {m.shape}")
    parents = skeleton.parents
    parent_m = m[..., np.maximum(parents, 0), :, :]
    local = np.matmul(transform.inverse(parent_m), m)
    roots = parents < 0
    local[..., roots, :, :] = m[..., roots, :, :]
    t, r, s = transform.to_trs(local)
    return Pose(t, r, s)


def _step(parent_rotation: Float, parent_position: Float, rotation: Float, offset: Float
          ) -> tuple[Float, Float]:  # fmt: skip
    """:func:`joint_to_model` without the checks (trusted callers in this module)."""
    return (
        quat.multiply(parent_rotation, rotation),
        parent_position + quat.rotate(parent_rotation, offset),
    )


def joint_to_model(
    parent_rotation: ArrayLike,
    parent_position: ArrayLike,
    rotation_local: ArrayLike,
    translation_local: ArrayLike,
) -> tuple[Float, Float]:
    """One step of forward kinematics in quaternion form (unit scale), broadcast over ``...``.

    From a parent's model rotation ``(..., 4)`` and position ``(..., 3)`` and a joint's local
    rotation ``(..., 4)`` and translation ``(..., 3)``: the joint's model rotation
    ``parent_rotation * rotation_local`` and position
    ``parent_position + rotate(parent_rotation, translation_local)``, as
    ``(rotation (..., 4), position (..., 3))`` over the broadcast batch. For code that poses
    joints one at a time because each joint's local rotation depends on its parent's solved
    frame (the VR avatar).
    """
    pr = as_float(parent_rotation, "parent_rotation", (4,))
    pp = as_float(parent_position, "parent_position", (3,))
    r = as_float(rotation_local, "rotation_local", (4,))
    t = as_float(translation_local, "translation_local", (3,))
    batch = broadcast("joint_to_model", pr[..., 0], pp[..., 0], r[..., 0], t[..., 0])
    rot, pos = _step(pr, pp, r, t)
    if rot.shape[:-1] != batch:
        rot = np.broadcast_to(rot, (*batch, 4)).copy()
    if pos.shape[:-1] != batch:
        pos = np.broadcast_to(pos, (*batch, 3)).copy()
    return rot, pos


def model_rotations(skeleton: Skeleton, rotation: ArrayLike) -> Float:
    """Model-space rotations ``(..., J, 4)`` of local rotations ``(..., J, 4)`` (unit x, y, z,
    w): ``model[j] = model[parent[j]] * rotation[j]``, the rotation part of
    :func:`local_to_model` for a pose without scale, as quaternions. One loop over joints."""
    r = as_float(rotation, "rotation", (4,))
    if r.ndim < 2 or r.shape[-2] != len(skeleton):
        raise ValidationError(f"rotation: expected shape (..., {len(skeleton)}, 4), got {r.shape}")
    work = r[..., 0].size
    if (family := _kernels.load("fk", work)) is not None:
        out = np.empty(r.shape)
        par = _kernels.flat(skeleton.parents, np.int32)
        _kernels.run(family, "model_rotations", work, par, _kernels.flat(r), out.reshape(-1),
                     fresh=(out,))  # fmt: skip
        return out
    out = np.array(r, dtype=np.float64, copy=True)
    for j, p in enumerate(skeleton.parents.tolist()):
        if p >= 0:
            out[..., j, :] = quat.multiply(out[..., p, :], r[..., j, :])
    return out


def _chain_parents(parents: ArrayLike, count: int) -> list[int]:
    try:
        par = np.asarray(parents)
    except (TypeError, ValueError):
        par = np.asarray([], dtype=np.float64)
    if par.ndim != 1 or not np.issubdtype(par.dtype, np.integer) or par.size != count:
        raise ValidationError(
            f"parents: expected {count} integer indices (K,), got {par.dtype} {par.shape}"
        )
    bad = (par >= np.arange(count)) | (par < -1)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValidationError(
            f"parents: expected -1 or an index below the joint's own, got {int(par[k])} at {k}"
        )
    return [int(p) for p in par]


def chain_to_model(
    parents: ArrayLike,
    rotation_local: ArrayLike,
    offsets: ArrayLike,
    *,
    root_rotation: ArrayLike | None = None,
    root_position: ArrayLike | None = None,
) -> tuple[Float, Float]:
    """Model rotations ``(..., K, 4)`` and positions ``(..., K, 3)`` of a chain (or tree) of
    K joints, batch-first and broadcast over ``...``; a loop over the K joints only.

    ``parents (K,)``: each joint's parent among the K (``parents[k] < k``), -1 for a root
    joint, which hangs from a given frame. ``rotation_local (..., K, 4)``: local rotations
    (unit x, y, z, w). ``offsets (..., K, 3)``: the vector from each joint's parent to the
    joint in the parent's rotated frame (a local translation, unit scale). A joint ``k`` with
    a parent ``p`` has rotation ``rotation[p] * rotation_local[k]`` and position
    ``position[p] + rotate(rotation[p], offsets[k])`` (:func:`joint_to_model`).
    ``root_rotation (..., K, 4)``: the model rotation of each root joint's parent frame
    (default identity); a root joint's rotation is ``root_rotation[k] * rotation_local[k]``.
    ``root_position (..., K, 3)``: the model position of each root joint (default
    ``rotate(root_rotation[k], offsets[k])``: its parent frame at the origin); given, the
    roots' offsets are not used. Rows of non-root joints in ``root_*`` are ignored.
    """
    r = as_float(rotation_local, "rotation_local", (4,))
    o = as_float(offsets, "offsets", (3,))
    if r.ndim < 2 or o.ndim < 2 or r.shape[-2] != o.shape[-2]:
        raise ValidationError(
            f"offsets: expected shape (..., K, 3) with the K={r.shape[-2] if r.ndim > 1 else '?'}"
            f" joints of rotation_local, got {o.shape}"
        )
    count = r.shape[-2]
    par = _chain_parents(parents, count)
    rr = None if root_rotation is None else as_float(root_rotation, "root_rotation", (4,))
    rp = None if root_position is None else as_float(root_position, "root_position", (3,))
    batch = broadcast(
        "chain_to_model", r[..., 0], o[..., 0],
        *(() if rr is None else (rr[..., 0],)), *(() if rp is None else (rp[..., 0],)),
    )  # fmt: skip
    if batch[-1] != count:
        raise ValidationError(
            f"root_rotation, root_position: expected {count} rows (..., {count}, .), the joints "
            f"of rotation_local, got a batch of {batch}"
        )
    r = np.broadcast_to(r, (*batch, 4))
    o = np.broadcast_to(o, (*batch, 3))
    rr = None if rr is None else np.broadcast_to(rr, (*batch, 4))
    rp = None if rp is None else np.broadcast_to(rp, (*batch, 3))
    rot = np.empty((*batch, 4))
    pos = np.empty((*batch, 3))
    work = int(np.prod(batch))
    if (family := _kernels.load("fk", work)) is not None:
        none = np.empty(0)
        args = [_kernels.flat(a) if a is not None else none for a in (r, o, rr, rp)]
        outs = (rot.reshape(-1), pos.reshape(-1))
        _kernels.run(family, "chain_to_model", work, _kernels.flat(par, np.int32), *args, *outs,
                     fresh=outs)  # fmt: skip
        return rot, pos
    for k, p in enumerate(par):
        if p >= 0:
            rot[..., k, :], pos[..., k, :] = _step(
                rot[..., p, :], pos[..., p, :], r[..., k, :], o[..., k, :]
            )
            continue
        if rr is None:
            rot[..., k, :] = r[..., k, :]
            pos[..., k, :] = o[..., k, :] if rp is None else rp[..., k, :]
            continue
        base = rr[..., k, :]
        rot[..., k, :] = quat.multiply(base, r[..., k, :])
        pos[..., k, :] = quat.rotate(base, o[..., k, :]) if rp is None else rp[..., k, :]
    return rot, pos
