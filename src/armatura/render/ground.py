"""The ground grid under a stick-figure preview: lines ``step`` apart on a 1-2-5 scale.

Pure numpy; +Y up (docs/conventions.md), any length unit (the step follows the motion's size).
"""

from __future__ import annotations

import math

import numpy as np

from armatura._checks import Float

__all__ = ["ground_grid", "nice_step"]


def nice_step(span: float) -> float:
    """A 1-2-5 step close to ``span``."""
    power = 10.0 ** math.floor(math.log10(span))
    return power * min((1.0, 2.0, 5.0, 10.0), key=lambda m: abs(math.log(m * power / span)))


def ground_grid(low: Float, high: Float, ground: float) -> Float:
    """Ground grid segments ``(L, 2, 3)`` on ``y = ground`` around the motion's footprint."""
    span = max(float(high[0] - low[0]), float(high[2] - low[2]), float(high[1] - low[1]), 1e-9)
    step = nice_step(span / 6.0)
    lo, hi = low[[0, 2]] - 0.3 * span, high[[0, 2]] + 0.3 * span
    xs = np.arange(math.ceil(lo[0] / step), math.floor(hi[0] / step) + 1) * step
    zs = np.arange(math.ceil(lo[1] / step), math.floor(hi[1] / step) + 1) * step
    along_z = [[[x, ground, lo[1]], [x, ground, hi[1]]] for x in xs]
    along_x = [[[lo[0], ground, z], [hi[0], ground, z]] for z in zs]
    return np.array(along_z + along_x, dtype=np.float64).reshape(-1, 2, 3)
