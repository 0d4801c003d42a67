"""Top-down crowd previews: agents as discs on the ground plane, GIF or MP4 out.

The view looks down the -Y axis: world +X is right on screen and +Z is up. **Framing rule**
(:func:`crowd_framing`): the box holding every present agent's disc, the player's personal-space
ring (:data:`PERSONAL_SPACE` m around it) and every obstacle vertex, over all frames, grows by
:data:`MARGIN` m on each side; one scale (pixels per meter) for both axes fits the box in the
image, centred: world ``(x, z)`` is pixel ``(W/2 + (x - cx) k, H/2 - (z - cz) k)``, pixel
``(i, j)`` covering ``[i, i+1) x [j, j+1)``.

Drawn: solid obstacles (counter-clockwise) as filled grey polygons, boundaries (clockwise) as
walls, and a 1 m ground grid (5 m when meters are small), once
into the background of a reused off-screen figure; per frame (blitting, as
:mod:`armatura.render.preview` does) one :class:`~matplotlib.collections.EllipseCollection` of
agent discs of their radii, a thin gaze line per agent (green while it looks at the player, grey
otherwise), a short dark tick along each heading, and the player as a red disc inside its
personal-space ring. An agent whose position is NaN is absent that frame (not drawn), as is the
player where ``player`` is NaN. Headings and gaze yaws are ``atan2(x, z)`` angles (0 faces +Z).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, check_size
from armatura.errors import ValidationError
from armatura.render._mpl import (
    EllipseCollection,
    LineCollection,
    PolyCollection,
    agg_figure,
    canvas_rgb,
    to_rgba_array,
)
from armatura.render.preview import BACKGROUND
from armatura.render.video import write_frames

__all__ = [
    "MARGIN",
    "PERSONAL_SPACE",
    "crowd_framing",
    "render_crowd_frames",
    "write_crowd_preview",
]

Progress = Callable[[int, int], None]
PERSONAL_SPACE = 1.2
"""Radius (m) of the ring drawn around the player (Hall's personal distance)."""
MARGIN = 0.5
"""Meters of ground shown beyond the framed box on each side."""
PLAYER_RADIUS = 0.25
_AGENT, _EDGE, _OBSTACLE, _GRID = "#5b8cc8", "#2b4f7e", "#9d9d96", "#e2e2da"
_PLAYER, _RING, _LOOK, _GAZE, _TICK = "#d62728", "#e89a9a", "#1a9850", "#a0a0a0", "#1b1b1b"
_INKS = (BACKGROUND, _AGENT, _EDGE, _OBSTACLE, _GRID, _PLAYER, _RING, _LOOK, _GAZE, _TICK)
_GAZE_LENGTH = 1.5  # m


def _array(x: ArrayLike, name: str, shape: tuple[int, ...], nan: bool) -> Float:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError(f"{name}: expected an array of numbers") from exc
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    if np.any(np.isinf(arr)) or (not nan and np.any(np.isnan(arr))):
        raise ValidationError(f"{name}: expected finite numbers{' or NaN' if nan else ''}")
    return arr


def _polygons(obstacles: Sequence[ArrayLike]) -> list[Float]:
    out = []
    for k, poly in enumerate(obstacles):
        arr = np.asarray(poly, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] < 3 or not np.isfinite(arr).all():
            raise ValidationError(f"obstacles[{k}]: expected finite (K >= 3, 2), got {arr.shape}")
        out.append(arr)
    return out


def crowd_framing(
    positions: Float, radii: Float, player: Float | None, obstacles: Sequence[Float], size: Any
) -> tuple[Float, float]:
    """``(centre (2,), pixels per meter)`` by the framing rule of the module docstring."""
    width, height = check_size(size)
    r = np.broadcast_to(radii, positions.shape[:2])
    present = np.all(np.isfinite(positions), axis=-1)
    lows = [(positions - r[..., None])[present]]
    highs = [(positions + r[..., None])[present]]
    if player is not None:
        seen = player[np.all(np.isfinite(player), axis=-1)]
        lows.append(seen - PERSONAL_SPACE)
        highs.append(seen + PERSONAL_SPACE)
    lows += list(obstacles)
    highs += list(obstacles)
    low, high = np.concatenate(lows), np.concatenate(highs)
    if low.shape[0] == 0:
        low, high = np.zeros((1, 2)), np.zeros((1, 2))
    lo, hi = low.min(axis=0) - MARGIN, high.max(axis=0) + MARGIN
    return 0.5 * (lo + hi), float(min(width / (hi[0] - lo[0]), height / (hi[1] - lo[1])))


def _check(
    times: ArrayLike,
    positions: ArrayLike,
    radii: ArrayLike,
    player: ArrayLike | None,
    headings: ArrayLike | None,
    gaze_yaw: ArrayLike | None,
    looking: ArrayLike | None,
    obstacles: Sequence[ArrayLike],
    progress: Any,
) -> tuple[Float, Float, Float | None, Float | None, Float | None, NDArray[np.bool_] | None]:
    t = np.asarray(times, dtype=np.float64) if np.ndim(times) == 1 else np.zeros((0, 0))
    if t.ndim != 1 or t.size < 1 or not np.isfinite(t).all() or np.any(np.diff(t) <= 0):
        raise ValidationError(f"times: expected increasing finite seconds (T,), got {t.shape}")
    pos_shape = np.shape(positions)
    if len(pos_shape) != 3 or pos_shape[0] != t.size or pos_shape[2] != 2 or pos_shape[1] < 1:
        raise ValidationError(f"positions: expected shape (T={t.size}, N, 2), got {pos_shape}")
    n = pos_shape[1]
    pos = _array(positions, "positions", (t.size, n, 2), nan=True)
    r = _array(radii, "radii", (n,), nan=False)
    if np.any(r <= 0):
        raise ValidationError("radii: expected positive meters")
    pl = None if player is None else _array(player, "player", (t.size, 2), nan=True)
    hd = None if headings is None else _array(headings, "headings", (t.size, n), nan=True)
    gz = None if gaze_yaw is None else _array(gaze_yaw, "gaze_yaw", (t.size, n), nan=True)
    lk = None
    if looking is not None:
        lk = np.asarray(looking)
        if lk.dtype != np.bool_ or lk.shape != (t.size, n):
            raise ValidationError(
                f"looking: expected bool ({t.size}, {n}), got {lk.dtype} {lk.shape}"
            )
        if gz is None:
            raise ValidationError("looking: expected gaze_yaw with it (the lines it colours)")
    if progress is not None and not callable(progress):
        raise ValidationError(f"progress: expected a callable or None, got {progress!r}")
    return pos, r, pl, hd, gz, lk


def _grid(centre: Float, half: Float, scale: float) -> list[Float]:
    step = 1.0 if scale >= 12.0 else 5.0 if scale >= 2.5 else 25.0
    lo, hi = centre - half, centre + half
    xs = np.arange(np.ceil(lo[0] / step), np.floor(hi[0] / step) + 1) * step
    zs = np.arange(np.ceil(lo[1] / step), np.floor(hi[1] / step) + 1) * step
    return [np.array([[x, lo[1]], [x, hi[1]]]) for x in xs] + [
        np.array([[lo[0], z], [hi[0], z]]) for z in zs
    ]


def _frames(
    pos: Float,
    radii: Float,
    player: Float | None,
    headings: Float | None,
    gaze: Float | None,
    looking: NDArray[np.bool_] | None,
    obstacles: list[Float],
    size: tuple[int, int],
    title: str | None,
) -> Iterator[NDArray[np.uint8]]:
    """Each frame as an ``(H, W, 3)`` view of the canvas, valid until the next one."""
    width, height = size
    centre, scale = crowd_framing(pos, radii, player, obstacles, size)
    half = 0.5 * np.array([width, height]) / scale
    far = centre + 10.0 * half + 10.0  # where absent things go: off the image
    fig, canvas = agg_figure(size, facecolor=BACKGROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.add_collection(
        LineCollection(_grid(centre, half, scale), colors=_GRID, linewidths=0.6, zorder=0.5)
    )
    # counter-clockwise polygons are solid (filled); clockwise ones are boundaries (walls)
    area = [0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
            for p in obstacles]  # fmt: skip
    solid = [p for p, a in zip(obstacles, area, strict=True) if a > 0]
    walls = [p for p, a in zip(obstacles, area, strict=True) if a <= 0]
    if solid:
        ax.add_collection(
            PolyCollection(
                solid, facecolors=_OBSTACLE, edgecolors="#7a7a74", linewidths=0.8, zorder=1
            )
        )
    if walls:
        ax.add_collection(
            PolyCollection(walls, facecolors="none", edgecolors="#7a7a74", linewidths=2.5, zorder=1)
        )
    if title:
        fig.text(0.02, 0.98, title, ha="left", va="top", fontsize=max(6.0, height / 40.0))

    def discs(d: Float, face: Any, edge: str, lw: float, z: int) -> EllipseCollection:
        c = EllipseCollection(
            d, d, np.zeros_like(d), units="xy", offsets=np.zeros((d.size, 2)),
            offset_transform=ax.transData, facecolors=face, edgecolors=edge, linewidths=lw,
            animated=True, zorder=z,
        )  # fmt: skip
        ax.add_collection(c)
        return c

    def lines(color: str, lw: float, z: int) -> LineCollection:
        c = LineCollection([], colors=color, linewidths=lw, animated=True, zorder=z)
        ax.add_collection(c)
        return c

    gaze_lines, ticks = lines(_GAZE, 0.8, 3), lines(_TICK, 1.4, 5)
    agents = discs(2.0 * radii, _AGENT, _EDGE, 0.6, 4)
    ring = discs(np.array([2.0 * PERSONAL_SPACE]), "none", _RING, 1.2, 6)
    body = discs(np.array([2.0 * PLAYER_RADIUS]), _PLAYER, "#8c1a1a", 0.6, 7)
    look_rgba, gaze_rgba = to_rgba_array([_LOOK, _GAZE])
    present = np.all(np.isfinite(pos), axis=-1)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    canvas_rgb(canvas, size)
    for f in range(pos.shape[0]):
        canvas.restore_region(background)
        here = present[f]
        agents.set_offsets(np.where(here[:, None], pos[f], far))
        drawn: list[Any] = [agents]
        if gaze is not None:
            ok = here & np.isfinite(gaze[f])
            tip = pos[f, ok] + _GAZE_LENGTH * np.stack(
                [np.sin(gaze[f, ok]), np.cos(gaze[f, ok])], -1
            )
            gaze_lines.set_segments(list(np.stack([pos[f, ok], tip], axis=1)))
            sel = looking[f, ok] if looking is not None else np.zeros(int(ok.sum()), bool)
            gaze_lines.set_color(cast(Any, np.where(sel[:, None], look_rgba, gaze_rgba)))
            drawn.insert(0, gaze_lines)
        if headings is not None:
            ok = here & np.isfinite(headings[f])
            d = np.stack([np.sin(headings[f, ok]), np.cos(headings[f, ok])], -1)
            reach = 1.5 * radii[ok, None]
            ticks.set_segments(list(np.stack([pos[f, ok], pos[f, ok] + reach * d], axis=1)))
            drawn.append(ticks)
        if player is not None and np.all(np.isfinite(player[f])):
            ring.set_offsets(player[f][None])
            body.set_offsets(player[f][None])
            drawn += [ring, body]
        for artist in drawn:
            ax.draw_artist(artist)
        yield canvas_rgb(canvas, size)


def render_crowd_frames(
    times: ArrayLike,
    positions: ArrayLike,
    radii: ArrayLike,
    *,
    player: ArrayLike | None = None,
    headings: ArrayLike | None = None,
    gaze_yaw: ArrayLike | None = None,
    looking: ArrayLike | None = None,
    obstacles: Sequence[ArrayLike] = (),
    size: tuple[int, int] = (480, 480),
    title: str | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """Frames ``(H, W, 3)`` uint8 of the crowd, one per time (see the module docstring).

    ``positions (T, N, 2)`` and ``player (T, 2)`` are ``(x, z)`` m (NaN: absent), ``radii
    (N,)`` m, ``headings`` / ``gaze_yaw (T, N)`` rad, ``looking (T, N)`` bool (gaze lines green),
    ``obstacles`` ``(K, 2)`` polygons. Arguments are checked now; frames are drawn lazily, each a
    copy of its own."""
    pos, r, pl, hd, gz, lk = _check(
        times, positions, radii, player, headings, gaze_yaw, looking, obstacles, None
    )
    polys, wh = _polygons(obstacles), check_size(size)
    return (frame.copy() for frame in _frames(pos, r, pl, hd, gz, lk, polys, wh, title))


def write_crowd_preview(
    path: str | os.PathLike[str],
    times: ArrayLike,
    positions: ArrayLike,
    radii: ArrayLike,
    *,
    player: ArrayLike | None = None,
    headings: ArrayLike | None = None,
    gaze_yaw: ArrayLike | None = None,
    looking: ArrayLike | None = None,
    obstacles: Sequence[ArrayLike] = (),
    fps: float = 30.0,
    size: tuple[int, int] = (480, 480),
    title: str | None = None,
    progress: Progress | None = None,
) -> Path:
    """Draw as :func:`render_crowd_frames` does and write ``path``: ``.gif`` (looping) or ``.mp4``
    (H.264, yuv420p; odd sizes round up to even), one frame per time at ``fps``. Frames stream
    to the encoder and the file appears only when complete; ``progress(done, total)`` is called
    after each frame."""
    pos, r, pl, hd, gz, lk = _check(
        times, positions, radii, player, headings, gaze_yaw, looking, obstacles, progress
    )
    polys = _polygons(obstacles)
    total = pos.shape[0]

    def frames(wh: tuple[int, int]) -> Iterator[NDArray[np.uint8]]:
        for f, frame in enumerate(_frames(pos, r, pl, hd, gz, lk, polys, wh, title)):
            yield frame
            if progress is not None:
                progress(f + 1, total)

    return write_frames(path, frames, fps=fps, size=size, inks=_INKS)
