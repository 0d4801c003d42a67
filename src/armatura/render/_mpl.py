"""The matplotlib adapter: off-screen (Agg) figures of an exact pixel size, and their pixels.

The only module that imports matplotlib (checked by ``tests/test_layers.py``); the drawing
modules take the few matplotlib names they need from here. No pyplot: figures are plain
:class:`~matplotlib.figure.Figure` objects on their own Agg canvas, so nothing touches global
state or a GUI backend. Images are ``(H, W, 3)`` uint8 arrays.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection, PolyCollection
from matplotlib.colors import to_rgba, to_rgba_array
from matplotlib.figure import Figure
from numpy.typing import NDArray

__all__ = [
    "DPI",
    "EllipseCollection",
    "Figure",
    "FigureCanvasAgg",
    "LineCollection",
    "PolyCollection",
    "agg_figure",
    "canvas_rgb",
    "to_rgba",
    "to_rgba_array",
]

#: Dots per inch of every figure: a point (1/72 inch) is ``DPI / 72`` pixels.
DPI = 100.0


def agg_figure(
    size: tuple[int, int], *, facecolor: str = "white"
) -> tuple[Figure, FigureCanvasAgg]:
    """A figure of ``size = (width, height)`` pixels at :data:`DPI`, on its own Agg canvas."""
    width, height = size
    figure = Figure(figsize=(width / DPI, height / DPI), dpi=DPI, facecolor=facecolor)
    return figure, FigureCanvasAgg(figure)


def canvas_rgb(canvas: FigureCanvasAgg, size: tuple[int, int]) -> NDArray[np.uint8]:
    """The drawn canvas as an ``(H, W, 3)`` view of its buffer, valid until the next draw.

    Raises ``RuntimeError`` if the canvas is not ``size`` (figure sizes round; a guard against a
    one-pixel drift, which would be a bug here, not bad input)."""
    rgba = np.asarray(canvas.buffer_rgba())
    width, height = size
    if rgba.shape[:2] != (height, width):
        raise RuntimeError(f"canvas is {rgba.shape[:2]}, expected {(height, width)}")
    return rgba[..., :3]
