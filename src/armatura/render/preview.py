"""Stick-figure previews of joint motion: frames drawn with matplotlib (Agg), GIF or MP4 out.

Points are projected with a pinhole camera in numpy (:mod:`armatura.render.camera`, all frames
and joints at once); matplotlib (through :mod:`armatura.render._mpl`) only draws 2-D line
collections into one reused off-screen figure whose static layer (background, ground grid,
title) is drawn once; :mod:`armatura.render.encode` writes the files.

Conventions (docs/conventions.md): +Y up, right-handed, angles in radians, positions batch-first
``(F, J, 3)`` in any length unit (the camera is framed from the data), ``parents[j] < j`` with
``-1`` for roots. Image sizes are ``(width, height)``; frames come back as ``(F, H, W, 3)``
uint8. Pixel coordinates run right and down, pixel ``(i, j)`` covering ``[i, i+1) x [j, j+1)``.
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import (
    Float,
    check_names,
    check_parents,
    check_positions,
    check_size,
)
from armatura.errors import ValidationError
from armatura.render import encode
from armatura.render._mpl import DPI, LineCollection, agg_figure, canvas_rgb, to_rgba, to_rgba_array
from armatura.render.camera import Camera, clip_near, fit_camera
from armatura.render.ground import ground_grid
from armatura.render.video import SUFFIXES, write_frames

__all__ = ["BACKGROUND", "SUFFIXES", "Camera", "fit_camera", "render_frames", "write_preview"]

Progress = Callable[[int, int], None]
Frames = Iterator[NDArray[np.uint8]]

BACKGROUND = "#f4f4ef"
_GRID, _TRAIL, _SHADOW = "#cfcfc6", "#8a8a80", "#3c3c3c"
_CENTRE, _LEFT, _RIGHT = "#3b3b3b", "#2166ac", "#d6604d"
_MARKER = "#1a9850"  # tracked points (VR devices, mocap markers): green squares
_INKS = (BACKGROUND, _GRID, _TRAIL, _SHADOW, _CENTRE, _LEFT, _RIGHT, _MARKER)  # bg first

# --- scene ------------------------------------------------------------------------------------

_WORDS = re.compile(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+")


def _side(name: str) -> str:
    """``"left"``, ``"right"`` or ``"centre"`` from a joint name's words: ``LeftArm``,
    ``LHipJoint``, ``hand.L``, ``b_RightLeg01``, ``mixamorig:LeftHand`` (``LowerBack`` is not
    left: the first word is ``Lower``)."""
    for word in _WORDS.findall(name):
        if word.lower() in ("l", "left"):
            return "left"
        if word.lower() in ("r", "right"):
            return "right"
    return "centre"


def _frames(
    positions: Float,
    parents: NDArray[np.int32],
    size: tuple[int, int],
    camera: Camera,
    names: tuple[str, ...] | None,
    title: str | None,
    trail: int,
    markers: Float | None = None,
) -> Iterator[NDArray[np.uint8]]:
    """Yield each frame as an ``(H, W, 3)`` view of the canvas, valid until the next one."""
    width, height = size
    frames, joints, _ = positions.shape
    ground = float(positions[..., 1].min())
    on_ground = positions.copy()
    on_ground[..., 1] = ground
    pixels, depth = camera.project(positions, size)  # (F, J, 2), (F, J)
    shadow_px, _ = camera.project(on_ground, size)
    trail_px = shadow_px[:, 0]  # root path on the ground, (F, 2)

    child = np.flatnonzero(parents >= 0)
    bones = np.stack([pixels[:, child], pixels[:, parents[child]]], axis=2)  # (F, B, 2, 2)
    shadows = np.stack([shadow_px[:, child], shadow_px[:, parents[child]]], axis=2)
    bone_order = np.argsort(-(depth[:, child] + depth[:, parents[child]]), axis=1)
    joint_order = np.argsort(-depth, axis=1)  # far first, near drawn on top
    sides = [_side(n) for n in names] if names else ["centre"] * joints
    palette = {"left": _LEFT, "right": _RIGHT, "centre": _CENTRE}
    joint_rgba = to_rgba_array([palette[s] for s in sides])
    bone_rgba = joint_rgba[child]

    fig, canvas = agg_figure(size, facecolor=BACKGROUND)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.set_axis_off()
    ax.set_xlim(0.0, width)
    ax.set_ylim(height, 0.0)
    pt = 72.0 / DPI  # points per pixel
    line = max(1.5, min(width, height) / 130.0)
    grid = camera.project(
        clip_near(
            ground_grid(positions.min((0, 1)), positions.max((0, 1)), ground),
            camera,
            1e-3 * float(np.ptp(positions)) + 1e-9,
        ),
        size,
    )[0]
    ax.add_collection(LineCollection(list(grid), colors=_GRID, linewidths=0.8, zorder=1))
    if title:
        fig.text(
            0.02,
            0.98,
            title,
            ha="left",
            va="top",
            fontsize=max(6.0, height / 40.0),
            color="#444444",
        )

    def layer(lw: float, color: Any, z: int) -> LineCollection:
        lines = LineCollection(
            [],
            linewidths=lw * pt,
            colors=color,
            capstyle="round",
            joinstyle="round",
            animated=True,
            zorder=z,
        )
        ax.add_collection(lines)
        return lines

    # opaque blends of ground and shadow ink: overlapping bones do not darken into blobs
    soft = layer(3.0 * line, _mix(BACKGROUND, _SHADOW, 0.12), 2)
    hard = layer(1.5 * line, _mix(BACKGROUND, _SHADOW, 0.26), 2)
    path = layer(0.5 * line + 0.5, _TRAIL, 3)
    figure = layer(line, _CENTRE, 4)
    dots = ax.scatter(
        np.zeros(joints),
        np.zeros(joints),
        s=(2.1 * line * pt) ** 2,
        c=joint_rgba,
        edgecolors="none",
        animated=True,
        zorder=5,
    )
    marks = None
    if markers is not None:
        marker_px = camera.project(np.nan_to_num(markers), size)[0]
        marker_px[~np.all(np.isfinite(markers), axis=-1)] = np.nan  # lost: not drawn
        marks = ax.scatter(
            np.zeros(markers.shape[1]),
            np.zeros(markers.shape[1]),
            s=(3.2 * line * pt) ** 2,
            marker="s",
            facecolors="none",
            edgecolors=_MARKER,
            linewidths=0.6 * line * pt,
            animated=True,
            zorder=6,
        )
    trail_ramp = to_rgba_array([_TRAIL] * max(trail, 1))
    trail_ramp[:, 3] = np.linspace(0.0, 0.9, max(trail, 1))

    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    canvas_rgb(canvas, size)  # checks the pixel size before any frame is drawn
    for f in range(frames):
        canvas.restore_region(background)
        soft.set_segments(list(shadows[f]))
        hard.set_segments(list(shadows[f]))
        start = max(0, f - trail)
        steps = np.stack([trail_px[start:f], trail_px[start + 1 : f + 1]], axis=1)
        path.set_segments(list(steps))
        path.set_color(cast(Any, trail_ramp[trail_ramp.shape[0] - len(steps) :]))
        figure.set_segments(list(bones[f, bone_order[f]]))
        figure.set_color(cast(Any, bone_rgba[bone_order[f]]))
        dots.set_offsets(pixels[f, joint_order[f]])
        dots.set_facecolor(joint_rgba[joint_order[f]])
        for artist in (soft, hard, path, figure, dots):
            ax.draw_artist(artist)
        if marks is not None:
            marks.set_offsets(marker_px[f])
            ax.draw_artist(marks)
        yield canvas_rgb(canvas, size)


def render_frames(
    positions: ArrayLike,
    parents: ArrayLike,
    *,
    size: tuple[int, int] = (480, 480),
    camera: Camera | None = None,
    names: Sequence[str] | None = None,
    title: str | None = None,
    trail: int = 60,
    progress: Progress | None = None,
    markers: ArrayLike | None = None,
) -> NDArray[np.uint8]:
    """Render ``positions`` ``(F, J, 3)`` as a stick figure: ``(F, H, W, 3)`` uint8 frames.

    Each joint is joined to ``parents[j]`` (``-1``: a root). ``camera`` defaults to
    :func:`fit_camera`. With ``names``, left joints (``Left...``, ``L...``, ``...L``) and right
    ones get their own colours. The ground grid lies at the lowest height of the whole motion,
    with the bones' shadows and the last ``trail`` frames of joint 0's path drawn on it.
    ``progress(done, total)`` is called after each frame. ``markers (F, K, 3)`` are tracked points
    drawn as green squares (NaN: lost that frame, not drawn)."""
    args = _check_all(positions, parents, size, camera, names, trail, progress)
    pos, par, wh, cam, nm = args
    mk = _check_markers(markers, pos.shape[0])
    out = np.empty((pos.shape[0], wh[1], wh[0], 3), dtype=np.uint8)
    for f, frame in enumerate(_frames(pos, par, wh, cam, nm, title, trail, mk)):
        out[f] = frame
        if progress is not None:
            progress(f + 1, pos.shape[0])
    return out


def _check_all(
    positions: ArrayLike,
    parents: ArrayLike,
    size: Any,
    camera: Camera | None,
    names: Sequence[str] | None,
    trail: int,
    progress: Progress | None,
) -> tuple[Float, NDArray[np.int32], tuple[int, int], Camera, tuple[str, ...] | None]:
    pos = check_positions(positions)
    par = check_parents(parents, pos.shape[1])
    wh = check_size(size)
    if camera is not None and not isinstance(camera, Camera):
        raise ValidationError(f"camera: expected a Camera or None, got {type(camera).__name__}")
    if not isinstance(trail, int | np.integer) or isinstance(trail, bool) or trail < 0:
        raise ValidationError(f"trail: expected a frame count >= 0, got {trail!r}")
    if progress is not None and not callable(progress):
        raise ValidationError(f"progress: expected a callable or None, got {progress!r}")
    cam = camera if camera is not None else fit_camera(pos, size=wh)
    return pos, par, wh, cam, check_names(names, pos.shape[1])


def _check_markers(markers: ArrayLike | None, frames: int) -> Float | None:
    if markers is None:
        return None
    try:
        mk = np.asarray(markers, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValidationError("markers: expected an array of numbers") from exc
    if mk.ndim != 3 or mk.shape[0] != frames or mk.shape[2] != 3:
        raise ValidationError(f"markers: expected shape ({frames}, K, 3), got {mk.shape}")
    if np.any(np.isinf(mk)):
        raise ValidationError("markers: expected finite numbers or NaN (lost), got inf")
    return mk


# --- writers ----------------------------------------------------------------------------------


def write_preview(
    path: str | os.PathLike[str],
    positions: ArrayLike,
    parents: ArrayLike,
    *,
    fps: float = 30.0,
    size: tuple[int, int] = (480, 480),
    camera: Camera | None = None,
    names: Sequence[str] | None = None,
    title: str | None = None,
    trail: int = 60,
    progress: Progress | None = None,
    markers: ArrayLike | None = None,
) -> Path:
    """Render as :func:`render_frames` does and write ``path``: ``.gif`` (looping forever) or
    ``.mp4`` (H.264, yuv420p; an odd width or height is rounded up to even). Frames stream to
    the encoder; the file appears only when complete (temporary file, then ``os.replace``).

    GIF delays are whole centiseconds: they alternate (e.g. 30, 30, 40 ms at 30 fps) so the
    playback rate is exact on average, and identical consecutive frames merge into one."""

    def render(wh: tuple[int, int]) -> Iterator[NDArray[np.uint8]]:
        pos, par, wh, cam, nm = _check_all(positions, parents, wh, camera, names, trail, progress)
        mk = _check_markers(markers, pos.shape[0])
        total = pos.shape[0]

        def frames() -> Iterator[NDArray[np.uint8]]:
            for f, frame in enumerate(_frames(pos, par, wh, cam, nm, title, trail, mk)):
                yield frame
                if progress is not None:
                    progress(f + 1, total)

        return frames()

    return write_frames(path, render, fps=fps, size=size, encoders=_ENCODERS)


def _mix(a: str, b: str, t: float) -> tuple[float, float, float]:
    """Colour ``t`` of the way from ``a`` to ``b``."""
    rgb = (1.0 - t) * np.array(to_rgba(a)[:3]) + t * np.array(to_rgba(b)[:3])
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]))


#: Encoders by suffix, each ``(path, frames, fps) -> None`` (tests swap in broken ones).
_ENCODERS: dict[str, Callable[[Path, Frames, float], None]] = {
    ".gif": functools.partial(encode.write_gif, inks=_INKS),
    ".mp4": encode.write_mp4,
}
