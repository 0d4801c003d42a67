"""Forward kinematics: local TRS poses to model-space matrices, and back.

``local_to_model`` loops over joints only; every frame of a clip goes through in one call.
"""

from __future__ import annotations

import numpy as np

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.math import transform
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["local_to_model", "model_positions", "model_to_local"]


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


def local_to_model(skeleton: Skeleton, pose: Pose | None = None) -> Float:
    """Model-space matrices ``(..., J, 4, 4)`` of every joint of ``pose`` (default: rest).

    ``model[j] = model[parent[j]] @ T[j] @ R[j] @ S[j]``. The loop runs over joints; frames
    (any batch shape) are the last axis of a structure-of-arrays layout, so each step is a
    handful of contiguous array operations, done in cache-sized blocks of frames.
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
    result = np.empty((n, j_count, 4, 4))
    for start in range(0, n, BLOCK):  # blocks of frames, not a loop per frame
        stop = start + BLOCK
        _fk_block(
            skeleton.parents,
            rotation[start:stop],
            translation[start:stop],
            None if scale is None else scale[start:stop],
            result[start:stop],
        )
    return result.reshape(*batch, j_count, 4, 4)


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
