"""Skin weights: glTF's rules (non-negative, summing to 1, a few influences per vertex) and
automatic weights for generated meshes.

glTF 2.0, "Skinned Mesh Attributes": weights MUST NOT be negative; a joint MUST NOT appear
twice with non-zero weight for one vertex; float weights SHOULD sum to 1 as closely as
possible, the official validator allowing ``2e-7`` times the number of non-zero weights;
unused joint slots SHOULD be 0. Conventions: docs/conventions.md.
"""

from __future__ import annotations

import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.skeleton import check_parents
from armatura.skin._inputs import (
    GLTF_WEIGHT_TOLERANCE,
    finite,
    influences,
    vertex_array,
    warn_sums,
)

__all__ = ["automatic_weights", "limit_influences", "normalize_weights"]


def normalize_weights(weights: ArrayLike, *, tolerance: float = GLTF_WEIGHT_TOLERANCE) -> Float:
    """``weights (..., I)`` scaled so that each row sums to 1.

    Rows whose sum misses 1 by more than ``tolerance`` times their number of non-zero weights
    (glTF's validator threshold by default) are reported with one
    :class:`~armatura.errors.ArmaturaWarning`; every row is divided by its sum. Negative or
    non-finite weights, and rows with no weight at all (nothing to scale: bind such vertices
    to a joint first), are a ValidationError.
    """
    w = as_float(weights, "weights")
    if w.ndim < 1:
        raise ValidationError(f"weights: expected shape (..., I), got {w.shape}")
    finite(w, "weights")
    if np.any(w < 0):
        idx = tuple(int(k) for k in np.argwhere(w < 0)[0])
        raise ValidationError(
            f"weights: expected non-negative weights (glTF), got {w[idx]} at {idx}"
        )
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ValidationError(f"tolerance: expected a finite number >= 0, got {tolerance}")
    sums = w.sum(axis=-1, keepdims=True)
    if np.any(sums == 0.0):
        rows = np.argwhere(sums[..., 0] == 0.0)
        raise ValidationError(
            f"weights: row {tuple(int(k) for k in rows[0])} has no non-zero weight "
            f"({len(rows)} such rows); expected at least one influence per vertex"
        )
    warn_sums(w, tolerance=tolerance, action="normalized", stacklevel=3, sums=sums[..., 0])
    return w / sums


def limit_influences(
    joints: ArrayLike, weights: ArrayLike, max_influences: int = 4
) -> tuple[NDArray[np.int32], Float]:
    """Keep each vertex's ``max_influences`` largest weights, renormalized to sum to 1.

    ``joints (V, I)``, ``weights (V, I)`` in; ``(joints (V, max_influences) int32,
    weights (V, max_influences))`` out, heaviest first (ties keep the earlier slot), padded
    with weight 0 and joint 0 when ``I < max_influences``, unused slots naming joint 0 (glTF).
    A joint listed twice with non-zero weight is merged into its first slot, with an
    :class:`~armatura.errors.ArmaturaWarning` (glTF forbids it). A vertex with no weight is
    a ValidationError.
    """
    if isinstance(max_influences, bool) or not isinstance(max_influences, int | np.integer):
        raise ValidationError(f"max_influences: expected an int, got {max_influences!r}")
    if max_influences < 1:
        raise ValidationError(f"max_influences: expected >= 1, got {max_influences}")
    j, w = influences(joints, weights)
    j, w = j.copy(), w.copy()
    merged = 0
    for a in range(j.shape[1]):
        for b in range(a + 1, j.shape[1]):
            dup = (j[:, a] == j[:, b]) & (w[:, b] > 0)
            if np.any(dup):
                merged += int(np.count_nonzero(dup & (w[:, a] > 0)))
                w[:, a] += np.where(dup, w[:, b], 0.0)
                w[:, b] = np.where(dup, 0.0, w[:, b])
    if merged:
        warnings.warn(
            f"joints: {merged} duplicate joint entries with non-zero weight merged "
            "(glTF: a joint must not appear twice for one vertex)",
            ArmaturaWarning,
            stacklevel=2,
        )
    return _top(j, w, int(max_influences))


def _top(j: NDArray[np.int32], w: Float, k: int) -> tuple[NDArray[np.int32], Float]:
    """The ``k`` heaviest slots of each row, renormalized; zero-weight slots name joint 0."""
    if j.shape[1] < k:
        pad = k - j.shape[1]
        j = np.concatenate([j, np.zeros((j.shape[0], pad), np.int32)], axis=1)
        w = np.concatenate([w, np.zeros((w.shape[0], pad))], axis=1)
    order = np.argsort(-w, axis=1, kind="stable")[:, :k]
    kept_w = np.take_along_axis(w, order, axis=1)
    kept_j = np.take_along_axis(j, order, axis=1)
    total = kept_w.sum(axis=1, keepdims=True)
    if np.any(total == 0.0):
        raise ValidationError(
            f"weights: vertex {int(np.argmax(total[:, 0] == 0.0))} has no non-zero weight; "
            "expected at least one influence per vertex"
        )
    kept_w = kept_w / total
    return np.where(kept_w > 0, kept_j, 0).astype(np.int32), kept_w


def automatic_weights(
    vertices: ArrayLike,
    joint_positions: ArrayLike,
    parents: ArrayLike,
    *,
    falloff: float = 4.0,
    max_influences: int = 4,
) -> tuple[NDArray[np.int32], Float]:
    """Skin weights from distances to the skeleton's bones, for generated meshes.

    ``vertices (V, 3)`` and ``joint_positions (J, 3)`` in the same (bind) space; ``parents
    (J,)`` as in :class:`~armatura.skeleton.Skeleton`. Joint ``j`` owns the segments from its
    position to each child's (the bones its rotation swings); a joint without children owns
    its point. With ``d_j`` a vertex's distance to the nearest geometry of joint ``j``, the raw
    weight is ``(d_min / d_j) ** falloff`` (1 for the nearest joint; scale-free, so meters and
    inches give the same weights); larger ``falloff`` is stiffer. The ``max_influences``
    heaviest are kept *smoothly*: the next weight down is subtracted before renormalizing,
    so a joint leaves the top set at weight 0 and neighbouring vertices never jump.
    Returns ``(joints (V, max_influences) int32, weights)``, heaviest first, rows summing
    to 1, unused slots joint 0 with weight 0.
    """
    x = vertex_array(vertices, "vertices", batched=False)
    pos = vertex_array(joint_positions, "joint_positions", batched=False)
    par = check_parents(parents)
    if par.size != pos.shape[0]:
        raise ValidationError(
            f"parents: expected {pos.shape[0]} entries (one per joint position), got {par.size}"
        )
    if pos.shape[0] == 0:
        raise ValidationError("joint_positions: expected at least one joint, got none")
    if not (np.isfinite(falloff) and falloff > 0):
        raise ValidationError(f"falloff: expected a finite number > 0, got {falloff}")
    if isinstance(max_influences, bool) or not isinstance(max_influences, int | np.integer):
        raise ValidationError(f"max_influences: expected an int, got {max_influences!r}")
    if max_influences < 1:
        raise ValidationError(f"max_influences: expected >= 1, got {max_influences}")
    k = int(max_influences)
    dist = np.full((x.shape[0], pos.shape[0]), np.inf)
    for child in range(pos.shape[0]):  # a loop over joints, vectorized over vertices
        p = int(par[child])
        if p >= 0:
            np.minimum(dist[:, p], _segment_distance(x, pos[p], pos[child]), out=dist[:, p])
    has_child = np.zeros(pos.shape[0], dtype=bool)
    has_child[par[par >= 0]] = True
    for j in np.flatnonzero(~has_child):
        dist[:, j] = np.linalg.norm(x - pos[j], axis=1)
    nearest = dist.min(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        raw = np.where(dist <= nearest, 1.0, (nearest / dist) ** falloff)
    return _smooth_top(raw, k)


def _segment_distance(x: Float, a: Float, b: Float) -> Float:
    """Distance of points ``x (V, 3)`` to the segment ``a``-``b`` (a point when ``a == b``)."""
    ab = b - a
    length2 = float(ab @ ab)
    t = np.zeros(x.shape[0]) if length2 == 0.0 else np.clip((x - a) @ ab / length2, 0.0, 1.0)
    return np.linalg.norm(x - a - t[:, None] * ab, axis=1)


def _smooth_top(raw: Float, k: int) -> tuple[NDArray[np.int32], Float]:
    """Top-``k`` of ``raw (V, J)`` minus the ``(k+1)``-th value, renormalized."""
    count, joint_count = raw.shape
    order = np.argsort(-raw, axis=1, kind="stable")[:, : k + 1]
    top = np.take_along_axis(raw, order, axis=1)
    below = top[:, k : k + 1] if joint_count > k else np.zeros((count, 1))
    kept = np.maximum(top[:, :k] - below, 0.0)
    total = kept.sum(axis=1, keepdims=True)
    tie = total[:, 0] <= 1e-12  # k + 1 joints exactly as near: plain truncation
    kept[tie] = top[tie, :k]
    total[tie] = kept[tie].sum(axis=1, keepdims=True)
    weights = kept / total
    joints = np.where(weights > 0, order[:, :k], 0).astype(np.int32)
    if joints.shape[1] < k:
        pad = k - joints.shape[1]
        joints = np.concatenate([joints, np.zeros((count, pad), np.int32)], axis=1)
        weights = np.concatenate([weights, np.zeros((count, pad))], axis=1)
    return joints, weights
