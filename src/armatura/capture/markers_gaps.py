"""Gaps in labelled marker trajectories filled: a spline for the short ones, a rigid-body fill
from three neighbouring markers for the long ones.

1. Short gaps (at most ``max_spline`` seconds): :func:`armatura.capture.clean_gaps.fill_gaps`
   (a cubic spline through every valid sample of the marker).
2. Long gaps, and the runs at the start and the end: the marker is carried by three *donor*
   markers on its segment. The donors are the three markers whose distance to it varies least
   over the frames where both are seen (on a rigid segment, not at all), skipping a donor that
   is nearly collinear with the two chosen. The donors span a frame (origin at the first, axes
   from the other two, Gram-Schmidt); the marker's coordinates in that frame are the median
   over the frames where all four are seen, and a lost sample is put back at those coordinates
   in every frame where the three donors are seen.

Samples that neither fill reaches stay NaN. The loops run over markers, never frames.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float
from armatura.capture.clean_gaps import fill_gaps
from armatura.errors import ValidationError

__all__ = ["MarkerGapFill", "fill_marker_gaps", "rigid_donors"]


@dataclass(frozen=True, slots=True)
class MarkerGapFill:
    """The filled ``positions (T, M, 3)``; ``spline`` and ``rigid`` (bool ``(T, M)``) mark the
    samples each fill put back, ``missing`` those still NaN."""

    positions: Float
    spline: NDArray[np.bool_]
    rigid: NDArray[np.bool_]
    missing: NDArray[np.bool_]


def _frame(a: Float, b: Float, c: Float) -> Float:
    """Orthonormal frames ``(..., 3, 3)`` (columns) spanned by the points a, b, c."""
    e1 = b - a
    e1 = e1 / np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(e1, c - a)
    e2 = e2 / np.linalg.norm(e2, axis=-1, keepdims=True)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def rigid_donors(positions: Float, marker: int, *, count: int = 3) -> list[int]:
    """The ``count`` markers whose distance to ``marker`` varies least (module docstring)."""
    seen = np.asarray(~np.isnan(positions).any(axis=2))
    d = np.linalg.norm(positions - positions[:, marker : marker + 1], axis=-1)
    both = seen & seen[:, marker : marker + 1]
    enough = both.sum(axis=0) >= 3
    spread = np.full(positions.shape[1], np.inf)
    with np.errstate(invalid="ignore"):
        spread[enough] = np.nanstd(np.where(both, d, np.nan)[:, enough], axis=0)
    spread[marker] = np.inf
    out: list[int] = []
    for k in np.argsort(spread, kind="stable"):
        if not np.isfinite(spread[k]) or len(out) == count:
            break
        if len(out) == 2:
            a, b, c = (positions[:, i] for i in (*out, int(k)))
            area = np.linalg.norm(np.cross(b - a, c - a), axis=-1)
            scale = np.linalg.norm(b - a, axis=-1) * np.linalg.norm(c - a, axis=-1)
            if not np.nanmedian(area / np.maximum(scale, 1e-12)) > 0.1:  # nearly collinear
                continue
        out.append(int(k))
    return out


def fill_marker_gaps(positions: Float, rate: float, *, max_spline: float = 0.1) -> MarkerGapFill:
    """``positions (T, M, 3)`` (NaN where lost, ``rate`` frames per second) with the gaps
    filled (module docstring)."""
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 3 or pos.shape[2] != 3 or pos.shape[0] == 0:
        raise ValidationError(f"positions: expected shape (T, M, 3), got {pos.shape}")
    if not (np.isfinite(rate) and rate > 0):
        raise ValidationError(f"rate: expected a positive frame rate, got {rate!r}")
    lost = np.asarray(np.isnan(pos).any(axis=2))
    times = np.arange(pos.shape[0]) / float(rate)
    if pos.shape[0] >= 4:
        spline = fill_gaps(pos, times, max_gap=max_spline)
        out, by_spline = spline.values.copy(), spline.filled
    else:
        out, by_spline = pos.copy(), np.zeros_like(lost)
    still = np.asarray(np.isnan(out).any(axis=2))
    rigid = np.zeros_like(lost)
    for m in np.flatnonzero(still.any(axis=0)):
        donors = rigid_donors(pos, int(m))
        if len(donors) < 3:
            continue
        a, b, c = (pos[:, i] for i in donors)
        ok = ~np.isnan(a + b + c).any(axis=-1)
        frame = np.full((pos.shape[0], 3, 3), np.nan)
        frame[ok] = _frame(a[ok], b[ok], c[ok])
        fit = ok & ~lost[:, m]
        if not fit.any():
            continue
        local = np.median(np.einsum("tji,tj->ti", frame[fit], pos[fit, m] - a[fit]), axis=0)
        put = ok & still[:, m]
        out[put, m] = a[put] + np.einsum("tij,j->ti", frame[put], local)
        rigid[put, m] = True
    return MarkerGapFill(out, by_spline, rigid, np.asarray(np.isnan(out).any(axis=2)))
