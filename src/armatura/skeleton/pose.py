"""Local joint transforms as TRS arrays: :class:`Pose`, batch-first ``(..., J, .)``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["Pose"]


@dataclass(frozen=True, slots=True)
class Pose:
    """Local TRS of every joint: ``translation (..., J, 3)``, ``rotation (..., J, 4)``
    (unit quaternions x, y, z, w) and ``scale (..., J, 3)``, all with the same leading shape.

    ``Pose(t, r, s)[k]`` indexes the batch axes (e.g. one frame of a sampled clip).
    """

    translation: Float
    rotation: Float
    scale: Float

    def __post_init__(self) -> None:
        t = as_float(self.translation, "translation", (3,))
        r = as_float(self.rotation, "rotation", (4,))
        s = as_float(self.scale, "scale", (3,))
        if t.ndim < 2:
            raise ValidationError(f"translation: expected shape (..., J, 3), got {t.shape}")
        if not (t.shape[:-1] == r.shape[:-1] == s.shape[:-1]):
            raise ValidationError(
                "pose: translation, rotation and scale must share their leading shape, got "
                f"{t.shape}, {r.shape}, {s.shape}"
            )
        for name, arr in (("translation", t), ("rotation", r), ("scale", s)):
            if not np.all(np.isfinite(arr)):
                raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
        object.__setattr__(self, "translation", t)
        object.__setattr__(self, "rotation", r)
        object.__setattr__(self, "scale", s)

    @classmethod
    def identity(cls, joint_count: int, shape: tuple[int, ...] = ()) -> Pose:
        """Zero translation, identity rotation, unit scale for ``joint_count`` joints."""
        return cls(
            np.zeros((*shape, joint_count, 3)),
            quat.identity((*shape, joint_count)),
            np.ones((*shape, joint_count, 3)),
        )

    @classmethod
    def from_arrays(
        cls,
        translation: ArrayLike,
        rotation: ArrayLike | None = None,
        scale: ArrayLike | None = None,
    ) -> Pose:
        """Build a pose, filling an omitted rotation / scale with the identity."""
        t = as_float(translation, "translation", (3,))
        r = quat.identity(t.shape[:-1]) if rotation is None else rotation
        s = np.ones(t.shape) if scale is None else scale
        return cls(t, np.asarray(r, dtype=np.float64), np.asarray(s, dtype=np.float64))

    @property
    def joint_count(self) -> int:
        return int(self.translation.shape[-2])

    @property
    def shape(self) -> tuple[int, ...]:
        """The batch shape (leading axes before the joint axis)."""
        return tuple(self.translation.shape[:-2])

    def __getitem__(self, index: Any) -> Pose:
        return Pose(self.translation[index], self.rotation[index], self.scale[index])

    def broadcast_to(self, shape: tuple[int, ...]) -> Pose:
        """The same pose repeated over batch ``shape``."""
        j = self.joint_count
        return Pose(
            np.broadcast_to(self.translation, (*shape, j, 3)).copy(),
            np.broadcast_to(self.rotation, (*shape, j, 4)).copy(),
            np.broadcast_to(self.scale, (*shape, j, 3)).copy(),
        )
