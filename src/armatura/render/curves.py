"""Plots of animation curves: a joint's channels over time, one subplot per channel, as PNG.

:func:`channel_series` turns a :class:`~armatura.anim.clip.Channel` into the numbers a subplot
shows (so tests can check them); :func:`plot_channels` draws them; :mod:`.joint_curves` picks
a joint's channels from a loaded file. Curves are sampled densely through
:func:`armatura.anim.interp.evaluate`, so Bezier, cubic and slerped segments show their true
shape, and every key lies on its curve, marked with a dot.

Rotations are shown as Euler angles in degrees when an order is given (intrinsic, as BVH
channels: ``"zxy"`` for ``Zrotation Xrotation Yrotation``; docs/conventions.md), unwrapped over
time so a turn past 180 degrees has no jump, else as quaternion components ``x, y, z, w`` kept on
one hemisphere. Times are seconds; translations are in the clip's length unit.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, check_size
from armatura.anim.clip import Channel
from armatura.anim.curves.tangents import align_hemispheres
from armatura.anim.interp import evaluate
from armatura.errors import ValidationError
from armatura.math.euler import as_euler
from armatura.render._mpl import DPI, agg_figure, canvas_rgb
from armatura.render.encode import write_png

__all__ = ["Series", "channel_series", "plot_channels"]

_COLOURS = {"x": "#d62728", "y": "#2ca02c", "z": "#1f77b4", "w": "#555555"}
_MIN_SIZE = (160, 120)


@dataclass(frozen=True, slots=True)
class Series:
    """One subplot: ``values (T, C)`` at ``times (T,)``, keys ``key_values (K, C)`` at
    ``key_times (K,)`` (those inside the sampled span), one legend name per column, the y-axis
    ``label`` with its unit and a ``legend`` title (the Euler order) or ``""``."""

    label: str
    components: tuple[str, ...]
    times: Float
    values: Float
    key_times: Float
    key_values: Float
    legend: str = ""


def channel_series(
    channel: Channel,
    times: ArrayLike,
    *,
    euler_order: str | None = None,
    length_unit: str = "file units",
) -> Series:
    """The curve of ``channel`` at strictly increasing ``times`` (seconds) and at its keys.

    Rotations become Euler angles in degrees for ``euler_order`` (intrinsic), unwrapped along
    time, or quaternion components without sign flips; the keys share the curve's unwrapping."""
    if not isinstance(channel, Channel):
        raise ValidationError(f"channel: expected a Channel, got {type(channel).__name__}")
    t = np.asarray(times, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValidationError(f"times: expected strictly increasing finite seconds, got {t!r}")
    track = channel.track
    keys = track.times[(track.times >= t[0]) & (track.times <= t[-1])]
    every = np.union1d(t, keys)
    rotation = channel.path == "rotation"
    values = evaluate(track, every, rotation=rotation).reshape(every.size, -1)
    if rotation and euler_order is not None:
        values = np.degrees(np.unwrap(as_euler(values, euler_order), axis=0))
        components, label = tuple(euler_order.lower()), "rotation (degrees)"
    elif rotation:
        values, components, label = (
            align_hemispheres(values),
            tuple("xyzw"),
            "rotation (quaternion)",
        )
    elif channel.path == "weights":
        components, label = tuple(f"w{i}" for i in range(values.shape[1])), "weights"
    else:
        unit = length_unit if channel.path == "translation" else "factor"
        components, label = tuple("xyz"), f"{channel.path} ({unit})"
    at = np.searchsorted(every, t)
    key_at = np.searchsorted(every, keys)
    legend = f"Euler {euler_order.lower()}" if rotation and euler_order is not None else ""
    return Series(label, components, t, values[at], keys, values[key_at], legend)


def plot_channels(
    path: str | os.PathLike[str],
    channels: Channel | Sequence[Channel],
    *,
    euler_order: str | None = None,
    start: float | None = None,
    end: float | None = None,
    title: str | None = None,
    length_unit: str = "file units",
    size: tuple[int, int] = (900, 600),
    samples: int = 2000,
) -> Path:
    """Write a PNG of ``channels`` (stacked subplots sharing the time axis) and return its path.

    ``start`` / ``end`` (seconds) default to the first and last key; ``samples`` evenly spaced
    times (plus every key in range) trace each curve. ``size`` is ``(width, height)`` pixels.
    Written atomically (temporary file, then ``os.replace``); arguments are checked first."""
    target = Path(path)
    if target.suffix.lower() != ".png":
        raise ValidationError(f"path: expected a .png file, got {target.suffix or '(none)'!r}")
    if not target.parent.is_dir():
        raise ValidationError(f"path: expected an existing directory, got {target.parent}")
    group = (channels,) if isinstance(channels, Channel) else tuple(channels)
    if not group or not all(isinstance(c, Channel) for c in group):
        raise ValidationError(f"channels: expected one or more Channel objects, got {channels!r}")
    width, height = check_size(size)
    if width < _MIN_SIZE[0] or height < _MIN_SIZE[1]:
        raise ValidationError(f"size: expected at least {_MIN_SIZE} for a plot, got {size!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 2:
        raise ValidationError(f"samples: expected an integer >= 2, got {samples!r}")
    if euler_order is not None:
        as_euler(np.array([0.0, 0.0, 0.0, 1.0]), euler_order)  # the library's order check
    low = min(c.track.start for c in group) if start is None else start
    high = max(c.track.end for c in group) if end is None else end
    if start is None and end is None and high <= low:  # a single key: show a second around it
        low, high = low - 0.5, high + 0.5
    if not (np.isfinite(low) and np.isfinite(high) and low < high):
        raise ValidationError(
            f"start, end: expected finite seconds with start < end, got {low}, {high}"
        )
    times = np.linspace(low, high, samples)
    series = [
        channel_series(c, times, euler_order=euler_order, length_unit=length_unit) for c in group
    ]
    if len({c.target for c in group}) > 1:  # name the joint when several are shown
        series = [
            replace(s, label=f"{c.target}: {s.label}") for s, c in zip(series, group, strict=True)
        ]
    image = _draw(series, (width, height), title)
    return write_png(target, image)


def _draw(series: list[Series], size: tuple[int, int], title: str | None) -> np.ndarray:
    """Render the subplots into an ``(H, W, 3)`` uint8 image."""
    width, height = size
    font = float(np.clip(np.sqrt(width * height) / 65.0, 8.0, 14.0))  # points
    figure, canvas = agg_figure(size, facecolor="white")
    figure.set_layout_engine("constrained")
    axes = figure.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
    for ax, s in zip(axes, series, strict=True):
        per_key = width * 0.8 / max(s.key_times.size, 1)  # pixels between keys, roughly
        dot = float(np.clip(0.7 * per_key * 72.0 / DPI, 1.2, 5.0))
        for i, name in enumerate(s.components):
            colour = _COLOURS.get(name)
            line = ax.plot(s.times, s.values[:, i], color=colour, lw=1.4, label=name, zorder=3)
            ax.plot(
                s.key_times,
                s.key_values[:, i],
                "o",
                ms=dot,
                mew=0,
                zorder=2,
                color=line[0].get_color(),
                alpha=0.55,
            )
        ax.plot([], [], "o", color="#777777", ms=4, mew=0, label=f"keys ({s.key_times.size})")
        ax.set_ylabel(s.label, fontsize=font)
        ax.tick_params(labelsize=0.9 * font)
        ax.grid(True, color="#e3e3e3", lw=0.8)
        ax.legend(
            title=s.legend or None,
            fontsize=0.85 * font,
            title_fontsize=0.85 * font,
            loc="upper left",
            bbox_to_anchor=(1.0, 1.0),
            frameon=False,
        )
        ax.set_xlim(s.times[0], s.times[-1])
    axes[-1].set_xlabel("time (s)", fontsize=font)
    if title:
        figure.suptitle(title, fontsize=1.2 * font)
    canvas.draw()
    return canvas_rgb(canvas, size).copy()
