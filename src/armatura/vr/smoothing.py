"""Smoothing a tracking trace with the one-euro filter before the solver sees it.

Consumer trackers jitter by a few millimetres; the solver passes that straight to the hands
(it reaches the targets exactly). :func:`smooth_trace` runs :func:`armatura.vr.filters.one_euro`
over every device's position and :func:`~armatura.vr.filters.one_euro_quat` over its rotation,
invalid samples held and the filter restarted when tracking returns.

The defaults are for meters: ``min_cutoff = 1.5`` Hz is a lag of ``1 / (2 pi 1.5)`` = 106 ms
while still (:func:`latency`), and ``beta = 4`` Hz per m/s brings the lag to about 15 ms
at 1 m/s, so reaching motions keep up while a resting hand stays still (Casiez et al. 2012 tune
it the same way: the lowest ``min_cutoff`` that removes the jitter at rest, then ``beta`` until
fast motions stop lagging).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armatura.errors import ValidationError
from armatura.vr.filters import latency_estimate, one_euro, one_euro_quat
from armatura.vr.trace import Trace

__all__ = ["Smoothing", "latency", "smooth_trace"]


@dataclass(frozen=True, slots=True)
class Smoothing:
    """One-euro settings for positions (``beta`` per m/s) and rotations (per rad/s)."""

    min_cutoff: float = 1.5
    beta: float = 4.0
    rotation_min_cutoff: float = 1.5
    rotation_beta: float = 0.5
    d_cutoff: float = 1.0

    def __post_init__(self) -> None:
        for name in ("min_cutoff", "beta", "rotation_min_cutoff", "rotation_beta", "d_cutoff"):
            value = float(getattr(self, name))
            positive = name != "beta" and name != "rotation_beta"
            if not np.isfinite(value) or value < 0 or (positive and value == 0):
                raise ValidationError(f"{name}: expected a finite number >= 0, got {value}")


def latency(smoothing: Smoothing = Smoothing(), *, speed: float = 0.0, rate: float = 90.0) -> float:
    """Seconds of lag the position filter adds at ``speed`` m/s (0: while still), sampled at
    ``rate`` Hz."""
    return float(
        latency_estimate(smoothing.min_cutoff, beta=smoothing.beta, speed=speed, rate=rate)
    )


def smooth_trace(trace: Trace, smoothing: Smoothing = Smoothing()) -> Trace:
    """``trace`` with every device's positions and rotations one-euro filtered."""
    if not isinstance(trace, Trace):
        raise ValidationError(f"trace: expected a Trace, got {type(trace).__name__}")
    if not isinstance(smoothing, Smoothing):
        raise ValidationError(f"smoothing: expected Smoothing, got {type(smoothing).__name__}")
    positions = one_euro(
        trace.positions,
        trace.times,
        min_cutoff=smoothing.min_cutoff,
        beta=smoothing.beta,
        d_cutoff=smoothing.d_cutoff,
        valid=trace.valid,
    )
    rotations = one_euro_quat(
        trace.rotations,
        trace.times,
        min_cutoff=smoothing.rotation_min_cutoff,
        beta=smoothing.rotation_beta,
        d_cutoff=smoothing.d_cutoff,
        valid=trace.valid,
    )
    positions = np.where(trace.valid[..., None], positions, np.nan)
    rotations = np.where(trace.valid[..., None], rotations, np.nan)
    return Trace(trace.times, positions, rotations, trace.valid)
