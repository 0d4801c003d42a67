"""Smoothing a tracking trace with the one-euro filter before the solver sees it.

Consumer trackers jitter by a few millimetres; the solver passes that straight to the hands
(it reaches the targets exactly). :func:`smooth_trace` runs :func:`armatura.vr.filters.one_euro`
over every device's position and :func:`~armatura.vr.filters.one_euro_quat` over its rotation,
invalid samples held and the filter restarted when tracking returns.

The defaults are for meters and were chosen on the noise-free CMU walk
(``tests/data/bvh/cmu_131_01_start_walk_stop.bvh``, hands at 1.15 m/s on average) and its
noisy trace (3 mm position and 0.01 rad rotation noise, 120 Hz): ``min_cutoff = 1.5`` Hz is a
lag of ``1 / (2 pi 1.5)`` = 106 ms while still (:func:`latency`), and ``beta = 40`` Hz per m/s
(derivative cutoff ``d_cutoff = 3`` Hz) brings it to 4.8 ms at 0.5 m/s and 2.9 ms at 1 m/s
(at 120 Hz), so a walking hand stays within 5 mm: the solved wrists are 3.7 mm (mean) from
the solve of the unsmoothed trace (the old defaults, ``beta = 4``, ``d_cutoff = 1``, missed
by 18 mm), while the noisy trace's jitter (mean jerk of the controller positions) drops 2.3x
(38,000 -> 16,500 m/s^3; the capture's own is 1,300); docs/vr-live.md has the figures. Rotations:
``rotation_min_cutoff = 1.5`` Hz, ``rotation_beta = 2`` Hz per rad/s (the grip offset turns
rotation lag into wrist position error). Casiez et al. 2012 tune the filter the same way: the
lowest ``min_cutoff`` that removes the jitter at rest, then ``beta`` until motion stops
lagging.

The filter starts on the first sample (``xhat = x``) and its derivative filter on the first
derivative, so there is no start-up transient (the derivative once started from zero and held
the cutoff low for ~0.2 s: a hand moving when tracking began lagged by up to half a metre).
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
    beta: float = 40.0
    rotation_min_cutoff: float = 1.5
    rotation_beta: float = 2.0
    d_cutoff: float = 3.0

    def __post_init__(self) -> None:
        for name in ("min_cutoff", "beta", "rotation_min_cutoff", "rotation_beta", "d_cutoff"):
            value = float(getattr(self, name))
            positive = name != "beta" and name != "rotation_beta"
            if not np.isfinite(value) or value < 0 or (positive and value == 0):
                raise ValidationError(f"{name}: expected a finite number >= 0, got {value}")


def latency(
    smoothing: Smoothing = Smoothing(),
    *,
    speed: float = 0.0,
    rate: float = 90.0,
    rotation: bool = False,
) -> float:
    """Seconds of lag the filter adds, once settled, behind a device moving at a steady
    ``speed`` (m/s; rad/s with ``rotation=True``, for the rotation filter), sampled at ``rate``
    Hz: ``1 / (2 pi fc)`` with the cutoff ``fc`` the speed gives
    (:func:`armatura.vr.filters.latency_estimate`). The position error it causes is about
    ``speed * latency``. Defaults at 90 Hz: 106 ms still, 5.2 ms at 0.5 m/s, 3.0 ms at 1 m/s,
    1.7 ms at 2 m/s; rotations 22 ms at 1 rad/s, 12 ms at 3 rad/s."""
    if not isinstance(smoothing, Smoothing):
        raise ValidationError(f"smoothing: expected Smoothing, got {type(smoothing).__name__}")
    if rotation:
        return float(latency_estimate(smoothing.rotation_min_cutoff, beta=smoothing.rotation_beta,
                                      speed=speed, rate=rate))  # fmt: skip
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
