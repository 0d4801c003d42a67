"""Pose blending: weighted blends, crossfades, additive layers and joint masks.

All functions take and return :class:`~armatura.skeleton.Pose` values, batch-first, and
broadcast over the batch axes (see ``docs/conventions.md`` and ``docs/blending.md``).

- :func:`blend` mixes ``N`` poses: translations and scales linearly, rotations by the
  normalized weighted quaternion sum on the short arc (every quaternion is first flipped into
  the hemisphere of the heaviest pose's quaternion). A weight of exactly 1 on one pose returns
  that pose bit for bit.
- :func:`crossfade` fades from ``a`` to ``b`` over ``[0, duration]`` along an easing curve.
- :func:`additive_delta` / :func:`apply_additive`: ``delta = conj(ref) * q``, ``t - t_ref``,
  ``s / s_ref``; applied as ``base * slerp(identity, delta, w)``, ``t + w dt``,
  ``s * (1 + w (ds - 1))``.
- :func:`mask_blend` / :func:`joint_mask`: per-joint layering (e.g. the upper body of one clip
  over the legs of another).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float, broadcast
from armatura.anim.curves.easing import ease
from armatura.errors import ArmaturaWarning, ValidationError
from armatura.math import quat
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = [
    "CURVES",
    "additive_delta",
    "apply_additive",
    "blend",
    "crossfade",
    "joint_mask",
    "mask_blend",
]

CURVES: tuple[str, ...] = ("smoothstep", "linear")
"""Crossfade curves besides the :mod:`armatura.anim.curves.easing` names."""

_SUM_TOLERANCE = 1e-9


def _check_same_joints(name: str, poses: Sequence[Pose]) -> int:
    counts = {p.joint_count for p in poses}
    if len(counts) != 1:
        raise ValidationError(f"{name}: poses must have the same joint count, got {sorted(counts)}")
    return counts.pop()


def _check_weights(weights: ArrayLike, count: int) -> Float:
    """Validated weights ``(..., N)``, normalized to sum to one (warning if they did not)."""
    w = as_float(weights, "weights")
    if w.ndim == 0 or w.shape[-1] != count:
        raise ValidationError(f"weights: expected shape (..., {count}), got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValidationError("weights: expected finite numbers, got NaN or inf")
    if np.any(w < 0):
        raise ValidationError("weights: expected weights >= 0, got a negative weight")
    total = w.sum(axis=-1, keepdims=True)
    if np.any(total <= 0):
        raise ValidationError("weights: expected a positive sum, got all zeros")
    if np.any(np.abs(total - 1.0) > _SUM_TOLERANCE):
        warnings.warn("weights: do not sum to 1; normalized", ArmaturaWarning, stacklevel=3)
    return np.asarray(w / total, dtype=np.float64)


def _blend(poses: Sequence[Pose], w: Float) -> Pose:
    """Blend with weights ``w (..., N)`` already checked and summing to one."""
    n = len(poses)
    j = poses[0].joint_count
    shape = broadcast("blend", w[..., 0], *(p.translation[..., 0, 0] for p in poses))
    w = np.broadcast_to(w, (*shape, n))
    wk = [w[..., k, None, None] for k in range(n)]  # (..., 1, 1) each
    translation = np.zeros((*shape, j, 3))
    scale = np.zeros((*shape, j, 3))
    q = np.zeros((*shape, j, 4))
    # hemisphere of the heaviest pose, per batch item
    heaviest = np.argmax(w, axis=-1)[..., None, None]  # (..., 1, 1)
    ref = np.zeros((*shape, j, 4))
    for k, p in enumerate(poses):
        np.copyto(ref, p.rotation, where=heaviest == k)
    for k, p in enumerate(poses):
        translation += wk[k] * p.translation
        scale += wk[k] * p.scale
        flip = np.einsum("...i,...i->...", p.rotation, ref) < 0.0
        q += np.where(flip[..., None], -wk[k], wk[k]) * p.rotation
    rotation = q / np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    # a weight of exactly one returns that pose bit for bit
    for k, p in enumerate(poses):
        one = w[..., k] == 1.0
        if np.any(one):
            sel = one[..., None, None]
            translation = np.where(sel, p.translation, translation)
            rotation = np.where(sel, p.rotation, rotation)
            scale = np.where(sel, p.scale, scale)
    return Pose(translation, rotation, scale)


def blend(poses: Sequence[Pose], weights: ArrayLike) -> Pose:
    """Weighted blend of ``N`` poses with the same joint count.

    ``weights`` is ``(N,)`` or ``(..., N)``; it broadcasts against the poses' batch shapes.
    Weights must be finite, ``>= 0`` and have a positive sum; they are normalized (with an
    :class:`~armatura.errors.ArmaturaWarning` when they do not sum to 1 within ``1e-9``).
    Translations and scales mix linearly; rotations are the normalized weighted sum of the
    quaternions, each flipped into the hemisphere of the heaviest pose's quaternion first.
    A weight of exactly 1 on one pose returns that pose exactly.
    """
    poses = list(poses)
    if not poses:
        raise ValidationError("poses: expected at least one pose, got none")
    for p in poses:
        if not isinstance(p, Pose):
            raise ValidationError(f"poses: expected Pose values, got {type(p).__name__}")
    _check_same_joints("blend", poses)
    return _blend(poses, _check_weights(weights, len(poses)))


def _curve(curve: str, alpha: Float) -> Float:
    if curve == "linear":
        return alpha
    if curve == "smoothstep":
        return alpha * alpha * (3.0 - 2.0 * alpha)
    try:
        return ease(curve, alpha)
    except ValidationError:
        raise ValidationError(
            "curve: expected 'smoothstep', 'linear' or an armatura.anim.curves.easing name, "
            f"got {curve!r}"
        ) from None


def crossfade(
    a: Pose, b: Pose, t: ArrayLike, *, duration: float, curve: str = "smoothstep"
) -> Pose:
    """Fade from ``a`` (at ``t <= 0``) to ``b`` (at ``t >= duration``) along ``curve``.

    ``t`` is seconds since the fade started, one per batch item (e.g. ``(T,)`` for ``T``
    frames); it broadcasts against the poses' batch shapes. ``curve`` is ``"smoothstep"``
    (``3 x^2 - 2 x^3``), ``"linear"`` or any :mod:`armatura.anim.curves.easing` name. The ends are
    exact: ``a`` itself before the fade and ``b`` itself after it.
    """
    _check_same_joints("crossfade", [a, b])
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0:
        raise ValidationError(f"duration: expected a finite number > 0, got {duration}")
    tt = as_float(t, "t")
    if not np.all(np.isfinite(tt)):
        raise ValidationError("t: expected finite numbers, got NaN or inf")
    alpha = _curve(curve, np.clip(tt / duration, 0.0, 1.0))
    w = np.stack([1.0 - alpha, alpha], axis=-1)
    # easings that overshoot (back, elastic) would need negative weights: keep them in [0, 1]
    w = np.clip(w, 0.0, 1.0)
    w = w / w.sum(axis=-1, keepdims=True)
    return _blend([a, b], w)


def additive_delta(pose: Pose, reference: Pose) -> Pose:
    """The additive layer that takes ``reference`` to ``pose``: rotation ``conj(ref) * q``,
    translation ``t - t_ref`` and scale ``s / s_ref`` (a zero reference scale is an error)."""
    _check_same_joints("additive_delta", [pose, reference])
    if np.any(reference.scale == 0.0):
        raise ValidationError("reference: scale must be non-zero for an additive delta")
    rotation = quat.multiply(quat.conjugate(reference.rotation), pose.rotation)
    translation = pose.translation - reference.translation
    scale = pose.scale / reference.scale
    return Pose(translation, rotation, scale)


def _pose_weight(weight: ArrayLike, name: str) -> Float:
    w = as_float(weight, name)
    if not np.all(np.isfinite(w)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    return w


def apply_additive(base: Pose, delta: Pose, weight: ArrayLike = 1.0) -> Pose:
    """``base`` with the additive layer ``delta`` applied at ``weight``.

    Rotation ``base * slerp(identity, delta, w)``, translation ``t + w dt``, scale
    ``s * (1 + w (ds - 1))``. ``weight`` is a scalar or one per batch item (it broadcasts
    against the batch shape). An identity delta leaves ``base`` unchanged exactly.
    """
    _check_same_joints("apply_additive", [base, delta])
    w = _pose_weight(weight, "weight")[..., None]  # (..., 1): per joint
    partial = quat.slerp(quat.identity(), delta.rotation, w)
    partial = partial / np.sqrt(np.einsum("...i,...i->...", partial, partial))[..., None]
    rotation = quat.multiply(base.rotation, partial)
    translation = base.translation + w[..., None] * delta.translation
    scale = base.scale * (1.0 + w[..., None] * (delta.scale - 1.0))
    return Pose(translation, rotation, scale)


def mask_blend(base: Pose, layer: Pose, mask: ArrayLike, weight: ArrayLike = 1.0) -> Pose:
    """Per-joint blend from ``base`` towards ``layer`` by ``mask (J,)`` (in ``[0, 1]``) times
    ``weight`` (a scalar or one per batch item): lerp for translation and scale, slerp for
    rotation. Joints whose mask is 0 keep ``base`` exactly; those at 1 (with weight 1) take
    ``layer`` exactly."""
    j = _check_same_joints("mask_blend", [base, layer])
    m = as_float(mask, "mask")
    if m.shape != (j,):
        raise ValidationError(f"mask: expected shape ({j},), got {m.shape}")
    if not np.all(np.isfinite(m)) or np.any(m < 0) or np.any(m > 1):
        raise ValidationError("mask: expected finite weights in [0, 1]")
    w = _pose_weight(weight, "weight")
    if np.any(w < 0) or np.any(w > 1):
        raise ValidationError("weight: expected weights in [0, 1]")
    alpha = w[..., None] * m  # (..., J)
    a3 = alpha[..., None]
    zero = a3 == 0.0
    one = a3 == 1.0
    translation = base.translation + a3 * (layer.translation - base.translation)
    translation = np.where(zero, base.translation, np.where(one, layer.translation, translation))
    scale = base.scale + a3 * (layer.scale - base.scale)
    scale = np.where(zero, base.scale, np.where(one, layer.scale, scale))
    rotation = quat.slerp(base.rotation, layer.rotation, alpha)
    rotation = np.where(zero, base.rotation, np.where(one, layer.rotation, rotation))
    return Pose(translation, rotation, scale)


def joint_mask(
    skeleton: Skeleton,
    roots: Sequence[str | int],
    *,
    exclude: Sequence[str | int] = (),
) -> Float:
    """``(J,)`` mask: 1 on the subtrees of ``roots``, 0 elsewhere and on the subtrees of
    ``exclude`` (e.g. ``joint_mask(sk, ["Spine"], exclude=["LeftShoulder"])``)."""
    if isinstance(roots, (str, int)):
        roots = [roots]
    if isinstance(exclude, (str, int)):
        exclude = [exclude]
    mask = np.zeros(len(skeleton))
    for root in roots:
        sub = skeleton.subtree(root)
        mask[sub.start : sub.stop] = 1.0
    for joint in exclude:
        sub = skeleton.subtree(joint)
        mask[sub.start : sub.stop] = 0.0
    return mask
