"""Hypothesis strategies shared by the test suite: float64 numpy arrays, batch-first.

Elements are drawn by hypothesis (not by a seeded generator), so the edge cases it favours, exact
zeros, ones and repeated values, show up: axis-aligned half turns, ``w == 0``, parallel vectors.
"""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from numpy.typing import NDArray

Float = NDArray[np.float64]

# batch shapes of up to two axes, each up to 4 long, including () for a single item
batch_shapes = hnp.array_shapes(min_dims=0, max_dims=2, min_side=1, max_side=4)


def _no_tiny(x: float) -> float:
    """Flush magnitudes below 1e-30 to zero: squares of 1e-160 underflow in any norm."""
    return x if abs(x) >= 1e-30 else 0.0


_unit_interval = st.floats(-1.0, 1.0, allow_nan=False, allow_subnormal=False).map(_no_tiny)


def _rows(batch: tuple[int, ...], n: int, elements: st.SearchStrategy[float]) -> st.SearchStrategy:
    return hnp.arrays(np.float64, (*batch, n), elements=elements)


def _fix_short_rows(x: Float, min_norm: float, fallback: Float) -> Float:
    """Replace rows shorter than ``min_norm`` by ``fallback`` (keeps hypothesis from rejecting)."""
    short = np.linalg.norm(x, axis=-1, keepdims=True) < min_norm
    return np.where(short, fallback, x)


@st.composite
def unit_quats(draw: st.DrawFn, batch: tuple[int, ...] | None = None) -> Float:
    """Unit quaternions ``(*batch, 4)``; a random batch shape when ``batch`` is None."""
    shape = draw(batch_shapes) if batch is None else batch
    q = draw(_rows(shape, 4, _unit_interval))
    q = _fix_short_rows(q, 1e-3, np.array([0.0, 0.0, 0.0, 1.0]))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@st.composite
def quats(draw: st.DrawFn, batch: tuple[int, ...] | None = None) -> Float:
    """Non-zero quaternions of any norm in about [1e-3, 200]: unit ones scaled."""
    q = draw(unit_quats(batch))
    scale = draw(st.floats(1e-3, 200.0))
    return q * scale


@st.composite
def vectors(
    draw: st.DrawFn, batch: tuple[int, ...] | None = None, *, min_norm: float = 0.0
) -> Float:
    """3-vectors with components in [-10, 10]; rows shorter than ``min_norm`` become +Y."""
    shape = draw(batch_shapes) if batch is None else batch
    v = draw(_rows(shape, 3, st.floats(-10.0, 10.0, allow_subnormal=False).map(_no_tiny)))
    if min_norm > 0.0:
        v = _fix_short_rows(v, min_norm, np.array([0.0, 1.0, 0.0]))
    return v


def angles(limit: float = 2.0 * np.pi) -> st.SearchStrategy[float]:
    """A single angle in radians in [-limit, limit]."""
    return st.floats(-limit, limit, allow_nan=False, allow_subnormal=False).map(_no_tiny)


@st.composite
def euler_angles(
    draw: st.DrawFn, batch: tuple[int, ...] | None = None, *, limit: float = 2.0 * np.pi
) -> Float:
    """Angle triples ``(*batch, 3)`` in [-limit, limit] radians."""
    shape = draw(batch_shapes) if batch is None else batch
    return draw(_rows(shape, 3, angles(limit)))
