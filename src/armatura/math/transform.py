"""Affine transforms as 4x4 matrices ``(..., 4, 4)``, column vectors (``p' = M @ p``).

TRS means ``M = T @ R @ S``: scale first, then rotate, then translate (glTF node order).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, as_quat, as_vec3, broadcast
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = [
    "compose",
    "from_trs",
    "identity",
    "inverse",
    "to_trs",
    "transform_points",
    "transform_vectors",
]


def identity(shape: int | tuple[int, ...] = ()) -> Float:
    """Identity matrices ``(*shape, 4, 4)``."""
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    return np.broadcast_to(np.eye(4), (*shape, 4, 4)).copy()


def from_trs(
    translation: ArrayLike | None = None,
    rotation: ArrayLike | None = None,
    scale: ArrayLike | None = None,
) -> Float:
    """``T @ R @ S`` as ``(..., 4, 4)``; omitted parts are the identity."""
    t = np.zeros(3) if translation is None else as_vec3(translation, "translation")
    r = quat.identity() if rotation is None else as_quat(rotation, "rotation")
    s = np.ones(3) if scale is None else as_vec3(scale, "scale")
    shape = broadcast("from_trs", t[..., 0], r[..., 0], s[..., 0])
    m = np.zeros((*shape, 4, 4))
    m[..., :3, :3] = quat.as_matrix(r) * s[..., None, :]
    m[..., :3, 3] = t
    m[..., 3, 3] = 1.0
    return m


def to_trs(matrix: ArrayLike) -> tuple[Float, Float, Float]:
    """Decompose affine matrices without shear into ``(translation, rotation, scale)``.

    A negative determinant is carried by a negative x scale (as three.js does). Zero scale
    axes give an identity rotation for that part.
    """
    m = as_float(matrix, "matrix", (4, 4))
    t = m[..., :3, 3].copy()
    basis = m[..., :3, :3]
    s = np.linalg.norm(basis, axis=-2)  # column norms
    det = np.linalg.det(basis)
    s[..., 0] = np.where(det < 0, -s[..., 0], s[..., 0])
    safe = np.where(s == 0.0, 1.0, s)
    rot = basis / safe[..., None, :]
    zero = s == 0.0
    if np.any(zero):
        rot = np.where(zero[..., None, :], np.eye(3), rot)
    return t, quat.from_matrix(rot), s


def compose(a: ArrayLike, b: ArrayLike) -> Float:
    """``a @ b``: apply ``b`` first, then ``a``."""
    return np.matmul(as_float(a, "a", (4, 4)), as_float(b, "b", (4, 4)))


def inverse(matrix: ArrayLike) -> Float:
    """Inverse of affine matrices (last row ``0 0 0 1``); singular matrices are an error."""
    m = as_float(matrix, "matrix", (4, 4))
    basis = m[..., :3, :3]
    det = np.linalg.det(basis)
    if np.any(np.abs(det) < 1e-300):
        raise ValidationError("matrix: cannot invert a singular transform (zero scale)")
    inv_basis = np.linalg.inv(basis)
    out = np.zeros_like(m)
    out[..., :3, :3] = inv_basis
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", inv_basis, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def transform_points(matrix: ArrayLike, points: ArrayLike) -> Float:
    """``M @ (p, 1)`` for points ``(..., 3)``."""
    m = as_float(matrix, "matrix", (4, 4))
    p = as_vec3(points, "points")
    return np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]


def transform_vectors(matrix: ArrayLike, vectors: ArrayLike) -> Float:
    """``M @ (v, 0)`` for directions ``(..., 3)`` (translation ignored)."""
    m = as_float(matrix, "matrix", (4, 4))
    v = as_vec3(vectors, "vectors")
    return np.einsum("...ij,...j->...i", m[..., :3, :3], v)
