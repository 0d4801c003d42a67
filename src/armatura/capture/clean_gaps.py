"""Gaps in captured motion: samples lost (a marker hidden, a joint the solver dropped) filled
from the samples around them, up to a longest gap.

A *gap* of one channel is a run of missing samples with a valid sample on each side; it spans
``end - start`` seconds, from the last valid sample before it to the first one after. Gaps of
at most ``max_gap`` seconds are filled; longer ones, and the missing runs at the start and the
end of a capture (nothing to interpolate towards), are left as they were and reported in
:attr:`GapFill.left`.

- :func:`fill_gaps`: vectors ``(T, ..., d)``, filled by a cubic spline (``scipy.interpolate.
  CubicSpline``, not-a-knot) through every valid sample of the channel. The last axis is the
  element: a sample is missing where any of its components is NaN, or where ``valid`` (bool,
  a prefix of ``values.shape[:-1]``, e.g. ``(T, N)`` for markers ``(T, N, 3)``) is False.
- :func:`fill_gaps_quat`: rotations ``(T, ..., 4)``, filled by slerp (short arc) between the
  two valid samples around the gap, at each sample's fraction of the gap's time.

Channels are batched: the previous and next valid sample of every sample comes from one
running maximum (minimum) over time, and the splines run once per distinct pattern of missing
samples (the channels that lost the same frames share one ``CubicSpline`` call), not per frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import CubicSpline

from armatura._checks import Float, as_float, positive, sample_times
from armatura.errors import ValidationError
from armatura.math import quat

__all__ = ["Gap", "GapFill", "fill_gaps", "fill_gaps_quat"]


@dataclass(frozen=True, slots=True)
class Gap:
    """A run of missing samples of the channel at batch index ``channel``: samples ``first`` to
    ``last`` (inclusive), between valid samples at ``start`` and ``end`` seconds (NaN where the
    run reaches the start or the end of the capture)."""

    channel: tuple[int, ...]
    first: int
    last: int
    start: float
    end: float

    @property
    def duration(self) -> float:
        """Seconds bridged (``end - start``; NaN at the ends of the capture)."""
        return self.end - self.start


@dataclass(frozen=True, slots=True)
class GapFill:
    """The values with the short gaps filled, the samples ``filled`` and still ``missing``
    (bool, the shape of the mask), and the gaps ``left`` (too long, or at an end)."""

    values: Float
    filled: NDArray[np.bool_]
    missing: NDArray[np.bool_]
    left: tuple[Gap, ...]


_Raw = tuple[int, int, int, float, float]


def _mask(values: Float, times: ArrayLike, valid: ArrayLike | None, element: int) -> tuple[
    Float, NDArray[np.bool_]]:  # fmt: skip
    t = sample_times(times, values, element)
    batch = values.shape[: values.ndim - element]
    finite = np.all(np.isfinite(values), axis=tuple(range(len(batch), values.ndim)))
    if valid is None:
        return t, finite
    mask = np.asarray(valid)
    if mask.dtype != np.bool_ or mask.ndim < 1 or mask.shape != batch[: mask.ndim]:
        raise ValidationError(
            f"valid: expected a bool array whose shape is a prefix of {batch}, got "
            f"{mask.dtype} {mask.shape}"
        )
    mask = np.broadcast_to(mask.reshape(mask.shape + (1,) * (len(batch) - mask.ndim)), batch)
    return t, mask & finite


def _neighbours(mask: NDArray[np.bool_]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """The index of the last valid sample at or before, and the first at or after, each sample
    of ``mask (T, C)`` (-1 and T where there is none)."""
    count = mask.shape[0]
    index = np.arange(count)[:, None]
    before = np.maximum.accumulate(np.where(mask, index, -1), axis=0)
    after = np.minimum.accumulate(np.where(mask, index, count)[::-1], axis=0)[::-1]
    return before, after


def _plan(
    t: Float, mask: NDArray[np.bool_], max_gap: float
) -> tuple[NDArray[np.bool_], NDArray[np.intp], NDArray[np.intp], tuple[_Raw, ...]]:
    """``(fill (T, C), before, after, gaps left)`` for a flat mask ``(T, C)``."""
    count = mask.shape[0]
    before, after = _neighbours(mask)
    inside = (before >= 0) & (after < count)
    span = np.where(inside, t[np.minimum(after, count - 1)] - t[np.maximum(before, 0)], np.inf)
    fill = ~mask & (span <= max_gap * (1 + 1e-9))
    first = ~mask & np.concatenate([np.ones((1, mask.shape[1]), bool), mask[:-1]])
    return fill, before, after, tuple(_left(t, first, fill, before, after))


def _left(t: Float, first: NDArray[np.bool_], fill: NDArray[np.bool_], before: NDArray[np.intp],
          after: NDArray[np.intp]) -> list[_Raw]:  # fmt: skip
    """The gaps not filled as ``(flat channel, first, last, start, end)``, in channel order."""
    k, c = np.nonzero(first & ~fill)
    order = np.lexsort((k, c))
    out = []
    for i, j in zip(k[order].tolist(), c[order].tolist(), strict=True):  # one per gap left
        b, a = int(before[i, j]), int(after[i, j])
        start = float(t[b]) if b >= 0 else float("nan")
        end = float(t[a]) if a < t.size else float("nan")
        out.append((j, i, a - 1, start, end))
    return out


def _gaps(raw: tuple[_Raw, ...], batch: tuple[int, ...]) -> tuple[Gap, ...]:
    return tuple(
        Gap(tuple(int(i) for i in np.unravel_index(j, batch)), f, last, s, e)
        for j, f, last, s, e in raw
    )


def fill_gaps(
    values: ArrayLike, times: ArrayLike, *, max_gap: float, valid: ArrayLike | None = None
) -> GapFill:
    """Vectors ``(T, ..., d)`` with gaps of at most ``max_gap`` seconds filled by a cubic
    spline through the channel's valid samples (see the module docstring)."""
    x = as_float(values, "values")
    limit = positive(max_gap, "max_gap", zero=True)
    t, mask = _mask(x, times, valid, 1)
    batch = mask.shape[1:]
    flat = mask.reshape(t.size, -1)
    out = x.reshape(t.size, flat.shape[1], -1).copy()
    fill, _, _, left = _plan(t, flat, limit)
    need = np.flatnonzero(fill.any(axis=0))
    if need.size:
        # the channels' masks as bytes, one key each, to group the channels that share one
        packed = np.ascontiguousarray(np.packbits(flat[:, need], axis=0).T)
        keys = packed.view(np.dtype((np.void, packed.shape[1]))).reshape(-1)
        _, first, group = np.unique(keys, return_index=True, return_inverse=True)
        for p, lead in enumerate(first.tolist()):  # one spline per pattern of missing samples
            channels = need[group.reshape(-1) == p]
            known = np.flatnonzero(flat[:, need[lead]])
            spline = CubicSpline(t[known], out[np.ix_(known, channels)], axis=0)
            rows = np.flatnonzero(fill[:, channels].any(axis=1))
            block = out[np.ix_(rows, channels)]
            where = fill[np.ix_(rows, channels)]
            block[where] = spline(t[rows])[where]
            out[np.ix_(rows, channels)] = block
    filled = fill.reshape(mask.shape)
    return GapFill(out.reshape(x.shape), filled, ~mask & ~filled, _gaps(left, batch))


def fill_gaps_quat(
    q: ArrayLike, times: ArrayLike, *, max_gap: float, valid: ArrayLike | None = None
) -> GapFill:
    """Rotations ``(T, ..., 4)`` with gaps of at most ``max_gap`` seconds filled by slerp
    between the valid samples around each gap (see the module docstring)."""
    x = as_float(q, "q", (4,))
    limit = positive(max_gap, "max_gap", zero=True)
    t, mask = _mask(x, times, valid, 1)
    batch = mask.shape[1:]
    flat = mask.reshape(t.size, -1)
    out = x.reshape(t.size, flat.shape[1], 4).copy()
    fill, before, after, left = _plan(t, flat, limit)
    k, c = np.nonzero(fill)
    if k.size:
        b, a = before[k, c], after[k, c]
        alpha = (t[k] - t[b]) / (t[a] - t[b])
        out[k, c] = quat.slerp(quat.normalize(out[b, c]), quat.normalize(out[a, c]), alpha)
    filled = fill.reshape(mask.shape)
    return GapFill(out.reshape(x.shape), filled, ~mask & ~filled, _gaps(left, batch))
