"""Flat-shaded previews of deforming triangle meshes (any mesh: the procedural head, a user's
face from glTF), GIF or MP4 out.

Per frame, in numpy: triangles facing away from the camera are culled (3-D test against the eye
point), the rest sorted back to front by mean depth (painter's algorithm; triangles flagged
``first`` are drawn before all others, e.g. eyeballs inside the skin) and shaded flat (Lambert:
ambient plus a key light from the upper left front, on the per-vertex colours). matplotlib
(through :mod:`armatura.render._mpl`) only fills one ``PolyCollection`` per frame in a reused
off-screen figure; :mod:`armatura.render.video` writes the files.

Conventions (docs/conventions.md): meters, +Y up, the model looks toward +Z; image sizes
``(width, height)``; frames ``(H, W, 3)`` uint8.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float
from armatura.render._mpl import PolyCollection, agg_figure, canvas_rgb
from armatura.render.camera import Camera
from armatura.render.preview import BACKGROUND

__all__ = ["framing_camera", "mesh_frames"]

Progress = Callable[[int, int], None]
Encoder = Callable[[Path, Iterator[NDArray[np.uint8]], float], None]

_LIGHT = np.array([-0.45, 0.55, 0.7]) / np.linalg.norm([-0.45, 0.55, 0.7])
_AMBIENT, _DIFFUSE = 0.38, 0.68


def framing_camera(
    positions: ArrayLike, *, azimuth: float = 0.35, elevation: float = 0.08, fov_y: float = 0.45
) -> Camera:
    """A camera from the front (+Z), ``azimuth`` radians towards +X and ``elevation`` above,
    framing the points ``(..., 3)`` (their bounding sphere fills ~90% of the image height)."""
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)
    low, high = p.min(axis=0), p.max(axis=0)
    centre = 0.5 * (low + high)
    radius = max(0.5 * float(np.linalg.norm(high - low)) * 0.78, 1e-6)
    direction = np.array(
        [
            math.sin(azimuth) * math.cos(elevation),
            math.sin(elevation),
            math.cos(azimuth) * math.cos(elevation),
        ]
    )
    distance = radius / math.sin(0.5 * fov_y) / 0.92
    return Camera(centre + distance * direction, centre, fov_y)


def mesh_frames(
    positions: Iterable[Float],
    triangles: NDArray[np.integer[Any]],
    colors: Float,
    *,
    total: int,
    size: tuple[int, int],
    camera: Camera,
    first: NDArray[np.bool_] | None = None,
    title: str | None = None,
    progress: Progress | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """Frames of the mesh ``triangles (N, 3)`` at each ``(V, 3)`` of ``positions`` (``total``
    of them), coloured by ``colors (V, 3)`` in [0, 1]; arguments are trusted (callers check)."""
    width, height = size
    tri = np.asarray(triangles)
    face_colors = np.asarray(colors, dtype=np.float64)[tri].mean(axis=1)
    draw_first = np.zeros(len(tri), dtype=bool) if first is None else np.asarray(first, bool)
    forward = camera.basis()[2]
    fig, canvas = agg_figure(size, facecolor=BACKGROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(0.0, width)
    ax.set_ylim(height, 0.0)
    polys = PolyCollection(
        [], closed=True, edgecolors="face", linewidths=0.35, antialiaseds=True, animated=True
    )
    ax.add_collection(polys)
    if title:
        fig.text(0.02, 0.98, title, ha="left", va="top", fontsize=max(6.0, height / 40.0))
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    for f, pos in enumerate(positions):
        a, b, c = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
        normal = np.cross(b - a, c - a)
        keep = np.flatnonzero(np.einsum("ij,ij->i", normal, camera.eye - a) > 0.0)
        depth = ((a[keep] + b[keep] + c[keep]) @ forward) / 3.0
        keep = keep[np.lexsort((-depth, ~draw_first[keep]))]  # flagged first, then far to near
        n = normal[keep]
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        shade = _AMBIENT + _DIFFUSE * np.clip(n @ _LIGHT, 0.0, None)
        rgb = np.clip(face_colors[keep] * shade[:, None], 0.0, 1.0)
        pixels, _ = camera.project(pos, size)
        canvas.restore_region(background)
        polys.set_verts(cast(Any, pixels[tri[keep]]))  # (N, 3, 2): one array, no list
        polys.set_facecolor(rgb)
        polys.set_edgecolor(rgb)
        ax.draw_artist(polys)
        yield canvas_rgb(canvas, size).copy()
        if progress is not None:
            progress(f + 1, total)
