"""Morph targets (blendshapes): ``base + sum_m w_m delta_m``, batch-first over weight sets.

glTF morph targets are per-vertex displacements (``POSITION``, ``NORMAL``, ``TANGENT``) applied
*before* skinning; morphed normals are renormalized. Conventions: docs/conventions.md.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, finite
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import transform

__all__ = ["apply_morph", "bake_pose", "target_from_meshes"]

#: glTF validator: |sum of a vertex's weights - 1| <= 2e-7 per non-zero weight
_WEIGHT_TOLERANCE = 2e-7


def _attribute(x: ArrayLike, name: str) -> Float:
    """A per-vertex attribute ``(V, C)``: positions, normals, texture coordinates..."""
    arr = as_float(x, name)
    if arr.ndim != 2:
        raise ValidationError(f"{name}: expected shape (V, C), e.g. (V, 3), got {arr.shape}")
    return finite(arr, name)


def apply_morph(
    base: ArrayLike,
    deltas: ArrayLike,
    weights: ArrayLike,
    *,
    clamp: bool = False,
    renormalize: bool = False,
) -> Float:
    """``base + sum_m weights[..., m] * deltas[m]``: ``(..., V, C)``, one matrix product.

    ``base (V, C)`` is the rest attribute (``C = 3`` for positions and normals), ``deltas
    (M, V, C)`` the targets' displacements (see :func:`target_from_meshes`), ``weights (...,
    M)`` one weight per target for each of any number of frames. Weights outside [0, 1]
    extrapolate (glTF allows any value); ``clamp=True`` clips them to [0, 1] first. Pass
    ``renormalize=True`` for normals: each result is scaled to unit length (one that cancels
    to zero stays zero, with an :class:`~armatura.errors.ArmaturaWarning`).
    """
    b = _attribute(base, "base")
    d = finite(deltas, "deltas")
    if d.ndim != 3 or d.shape[1:] != b.shape:
        raise ValidationError(
            f"deltas: expected shape (M, {b.shape[0]}, {b.shape[1]}) (targets x base), "
            f"got {d.shape}"
        )
    w = finite(weights, "weights")
    if w.ndim < 1 or w.shape[-1] != d.shape[0]:
        raise ValidationError(
            f"weights: expected shape (..., {d.shape[0]}) (one per target), got {w.shape}"
        )
    if clamp:
        w = np.clip(w, 0.0, 1.0)
    sets = math.prod(w.shape[:-1])
    flat = w.reshape(sets, d.shape[0]) @ d.reshape(d.shape[0], b.size)  # (B, V * C): one product
    out = flat.reshape(*w.shape[:-1], *b.shape) + b
    if not renormalize:
        return out
    length = np.linalg.norm(out, axis=-1, keepdims=True)
    zero = length == 0.0
    if np.any(zero):
        warnings.warn(
            f"apply_morph: {int(zero.sum())} morphed vectors have zero length and stay zero",
            ArmaturaWarning,
            stacklevel=2,
        )
    return np.divide(out, length, out=np.zeros_like(out), where=~zero)


def target_from_meshes(base: ArrayLike, shaped: ArrayLike) -> Float:
    """Morph deltas ``shaped - base``: ``base (V, C)``, ``shaped (..., V, C)`` (one sculpted
    mesh, or ``(M, V, C)`` for M targets) with the same vertices in the same order."""
    b = _attribute(base, "base")
    s = finite(shaped, "shaped")
    if s.ndim < 2 or s.shape[-2:] != b.shape:
        raise ValidationError(
            f"shaped: expected shape (..., {b.shape[0]}, {b.shape[1]}) (as base), got {s.shape}"
        )
    return s - b


def bake_pose(
    rest_positions: ArrayLike, joints: ArrayLike, weights: ArrayLike, palette: ArrayLike
) -> Float:
    """A skinned pose as a morph delta: ``lbs(rest, palette) - rest``.

    ``rest_positions (V, 3)``, ``joints (V, I)`` and ``weights (V, I)`` as for
    :func:`armatura.skin.skin_lbs`; ``palette (J, 4, 4)`` one frame's skinning matrices gives
    ``(V, 3)``, ``(M, J, 4, 4)`` gives ``(M, V, 3)``, ready as ``deltas`` of
    :func:`apply_morph` (e.g. corrective shapes, or a pose library on a mesh without a rig).
    Linear blend skinning, computed here directly (the morph layer does not import the skin
    layer): ``sum_i w_i palette[joint_i]`` applied to each rest position.
    """
    rest = _attribute(rest_positions, "rest_positions")
    if rest.shape[1] != 3:
        raise ValidationError(f"rest_positions: expected shape (V, 3), got {rest.shape}")
    j = np.asarray(joints)
    if j.ndim != 2 or j.shape[0] != rest.shape[0] or not np.issubdtype(j.dtype, np.integer):
        raise ValidationError(
            f"joints: expected integers of shape ({rest.shape[0]}, I), got {j.dtype} {j.shape}"
        )
    w = finite(weights, "weights")
    if w.shape != j.shape:
        raise ValidationError(f"weights: expected shape {j.shape} (as joints), got {w.shape}")
    if np.any(w < 0):
        raise ValidationError(f"weights: expected non-negative weights (glTF), got {w.min()}")
    pal = finite(palette, "palette", (4, 4))
    if pal.ndim < 3:
        raise ValidationError(f"palette: expected shape (..., J, 4, 4), got {pal.shape}")
    if j.size and (j.min() < 0 or j.max() >= pal.shape[-3]):
        raise ValidationError(
            f"joints: expected indices in [0, {pal.shape[-3]}) (the palette's joints), "
            f"got {int(j.min())}..{int(j.max())}"
        )
    nonzero = np.maximum(np.count_nonzero(w, axis=1), 1)
    if np.any(np.abs(w.sum(axis=1) - 1.0) > _WEIGHT_TOLERANCE * nonzero):
        warnings.warn(
            "weights: some vertices' weights do not sum to 1 (glTF); used as given",
            ArmaturaWarning,
            stacklevel=2,
        )
    blended = np.zeros((*pal.shape[:-3], rest.shape[0], 4, 4))
    for i in range(j.shape[1]):  # a loop over influence slots
        blended += w[:, i, None, None] * pal[..., j[:, i], :, :]
    return transform.transform_points(blended, rest) - rest
