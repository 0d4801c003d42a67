"""A pinhole camera for previews: :class:`Camera`, :func:`fit_camera`, near-plane clipping.

Pure numpy (all frames and joints projected at once); no drawing library is imported here.

Conventions (docs/conventions.md): +Y up, right-handed, angles in radians, positions in any
length unit (the camera is framed from the data). Image sizes are ``(width, height)``; pixel
coordinates run right and down, pixel ``(i, j)`` covering ``[i, i+1) x [j, j+1)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, check_positions, check_size
from armatura.errors import ValidationError

__all__ = ["Camera", "clip_near", "fit_camera"]


@dataclass(frozen=True, slots=True)
class Camera:
    """A pinhole camera at ``eye`` looking at ``target``; ``fov_y`` is the vertical field of view
    in radians. Validated on construction: finite, ``eye != target``, ``up`` not along the view."""

    eye: Float
    target: Float
    fov_y: float = 0.7
    up: Float = field(default_factory=lambda: np.array([0.0, 1.0, 0.0]))

    def __post_init__(self) -> None:
        for name in ("eye", "target", "up"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValidationError(
                    f"camera.{name}: expected 3 finite numbers, got {np.asarray(value).tolist()}"
                )
            object.__setattr__(self, name, value)
        if not (math.isfinite(self.fov_y) and 0.0 < self.fov_y < math.pi):
            raise ValidationError(f"camera.fov_y: expected radians in (0, pi), got {self.fov_y}")
        view = self.target - self.eye
        if np.linalg.norm(view) == 0.0:
            raise ValidationError(f"camera: expected eye != target, got both {self.eye.tolist()}")
        sin = np.linalg.norm(np.cross(view, self.up)) / np.linalg.norm(view)
        if not sin > 1e-6 * np.linalg.norm(self.up):
            raise ValidationError(f"camera.up: expected not parallel to the view, got {self.up}")

    def basis(self) -> tuple[Float, Float, Float]:
        """Unit ``(right, up, forward)`` vectors of the image plane and the viewing direction."""
        forward = (self.target - self.eye) / np.linalg.norm(self.target - self.eye)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        return right, np.cross(right, forward), forward

    def project(self, points: ArrayLike, size: tuple[int, int]) -> tuple[Float, Float]:
        """Pixel coordinates ``(..., 2)`` and depths ``(...)`` of world ``points`` ``(..., 3)``.

        Points at or behind the eye come back as NaN pixels (matplotlib leaves them out)."""
        right, up, forward = self.basis()
        rel = np.asarray(points, dtype=np.float64) - self.eye
        depth = rel @ forward
        width, height = size
        focal = 0.5 * height / math.tan(0.5 * self.fov_y)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.where(depth > 0.0, focal / depth, np.nan)
        pixels = np.stack(
            [0.5 * width + (rel @ right) * scale, 0.5 * height - (rel @ up) * scale], axis=-1
        )
        return pixels, depth


def fit_camera(
    positions: ArrayLike,
    *,
    size: tuple[int, int] = (480, 480),
    azimuth: float = 0.6,
    elevation: float = 0.33,
    fov_y: float = 0.7,
    margin: float = 0.88,
) -> Camera:
    """The default camera: it looks from the front (+Z) and side (+X, ``azimuth`` radians
    around +Y) and from above (``elevation`` radians) towards the motion, as close as it can
    while every joint of every frame, and its shadow on the ground, lies inside the central
    ``margin`` of the image; the projected motion is centred. The fit is exact: for a fixed
    view direction the constraints are linear in the eye position."""
    points = check_positions(positions).reshape(-1, 3)
    width, height = check_size(size)
    if not 0.0 < margin <= 1.0:
        raise ValidationError(f"margin: expected a fraction in (0, 1], got {margin!r}")
    low, high = points.min(axis=0), points.max(axis=0)
    shadows = points.copy()
    shadows[:, 1] = low[1]
    points = np.concatenate([points, shadows])
    direction = np.array(
        [
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
            math.cos(azimuth) * math.cos(elevation),
        ]
    )
    right, up, forward = Camera(direction, np.zeros(3), fov_y).basis()
    across, rise, along = points @ right, points @ up, points @ forward
    tan_y = margin * math.tan(0.5 * fov_y)
    tan_x = tan_y * width / height
    # In camera axes, eye (a, b, c) sees p when |across - a| <= tan_x (along - c), same for b:
    # c is feasible below the bounds below, and a, b are then the middles of their ranges.
    extent = float(np.linalg.norm(high - low)) or 1.0
    c = min(
        (np.min(across + tan_x * along) - np.max(across - tan_x * along)) / (2.0 * tan_x),
        (np.min(rise + tan_y * along) - np.max(rise - tan_y * along)) / (2.0 * tan_y),
        float(np.min(along)) - 0.05 * extent,
    )
    a = 0.5 * (np.min(across + tan_x * (along - c)) + np.max(across - tan_x * (along - c)))
    b = 0.5 * (np.min(rise + tan_y * (along - c)) + np.max(rise - tan_y * (along - c)))
    eye = a * right + b * up + c * forward
    centre = 0.5 * (low + high)
    return Camera(eye, eye + (float(centre @ forward) - c) * forward, fov_y)


def clip_near(segments: Float, camera: Camera, near: float) -> Float:
    """Segments ``(L, 2, 3)`` cut to the half-space at least ``near`` in front of the eye."""
    depth = (segments - camera.eye) @ camera.basis()[2]
    keep = (depth > near).any(axis=1)
    segments, depth = segments[keep].copy(), depth[keep]
    for end in (0, 1):
        cut = depth[:, end] <= near
        t = (near - depth[cut, end]) / (depth[cut, 1 - end] - depth[cut, end])
        seg = segments[cut]
        seg[:, end] += t[:, None] * (seg[:, 1 - end] - seg[:, end])
        segments[cut] = seg
    return segments
