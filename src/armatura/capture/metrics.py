"""The field's figures for a retarget: the round-trip error and the character's height.

:func:`normalized_mse` is the measure of Aberman et al. 2020 ("Skeleton-Aware Networks for
Deep Motion Retargeting"): the mean over frames and joints of the squared distance between two
sets of model-space joint positions, divided by the character's height squared, so a figure
says the same for a child and a giant. :func:`round_trip_error` applies it to source ->
target -> source: the source's poses against what comes back, over the source's role joints
(``joints="roles"``, what both skeletons can carry) or over every joint (``"all"``: the
unmapped ones return at rest). The height is the rest pose's extent along +Y
(:func:`character_height`, what ``armatura info`` prints). Foot skating is
:func:`armatura.motion.skating.clip_foot_skating`.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import finite, positive
from armatura.capture.retarget import RetargetMap, retarget
from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton, local_to_model

__all__ = ["character_height", "normalized_mse", "round_trip_error"]


def character_height(skeleton: Skeleton) -> float:
    """The extent of the rest joints along +Y (m for a skeleton in meters)."""
    y = local_to_model(skeleton)[:, 1, 3]
    return float(np.ptp(y)) if y.size else 0.0


def normalized_mse(a: ArrayLike, b: ArrayLike, height: float) -> float:
    """``mean |a - b|^2 / height^2`` over every frame and joint of positions ``(..., 3)``."""
    x = finite(a, "a", (3,))
    y = finite(b, "b", (3,))
    if x.shape != y.shape:
        raise ValidationError(f"b: expected shape {x.shape}, got {y.shape}")
    h = positive(height, "height")
    return float(np.mean(np.sum((x - y) ** 2, axis=-1)) / h**2)


def round_trip_error(
    mapping: RetargetMap, pose: Pose, *, joints: Literal["roles", "all"] = "roles"
) -> float:
    """Height-normalised MSE of source poses ``pose`` against source -> target -> source."""
    if joints not in ("roles", "all"):
        raise ValidationError(f"joints: expected 'roles' or 'all', got {joints!r}")
    skeleton = mapping.source.skeleton
    back = retarget(mapping.inverse(), retarget(mapping, pose))
    index = [mapping.source[r] for r in mapping.roles] if joints == "roles" else slice(None)
    a = local_to_model(skeleton, pose)[..., index, :, :][..., :3, 3]
    b = local_to_model(skeleton, back)[..., index, :, :][..., :3, 3]
    return normalized_mse(a, b, character_height(skeleton))
