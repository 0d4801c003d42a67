"""The default smoothing on the real CMU walk: the hands keep up, the noise goes down.

References: the noise-free simulated trace of the capture (its solve is exact at the hands),
the same trace with Gaussian noise, and the closed-form lag of the filter."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from armatura.anim import sample
from armatura.app.units import CMU_TO_METERS
from armatura.errors import ValidationError
from armatura.io import bvh
from armatura.skeleton import local_to_model
from armatura.vr.filters import one_euro
from armatura.vr.rig import rig_from_skeleton
from armatura.vr.simulate import DeviceOffsets, trace_from_motion
from armatura.vr.smoothing import Smoothing, latency, smooth_trace
from armatura.vr.solver import solve
from assets import TEST_DATA


def _jerk(p: np.ndarray) -> float:
    return float(np.mean(np.linalg.norm(np.diff(p, n=3, axis=0), axis=-1)))


def test_default_smoothing_keeps_walking_hands_within_5_mm_and_removes_jitter() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = bvh.read(TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh", scale=CMU_TO_METERS)
    times = np.arange(data.clip.start, data.clip.end, 1.0 / 120.0)
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
    offsets = DeviceOffsets()
    clean = trace_from_motion(data.skeleton, world, times, offsets=offsets)
    rig = rig_from_skeleton(data.skeleton)
    hands = [rig.left.hand, rig.right.hand]
    exact = solve(rig, clean, offsets=offsets).model[:, hands][..., :3, 3]
    smoothed = solve(rig, smooth_trace(clean), offsets=offsets).model[:, hands][..., :3, 3]
    error = np.linalg.norm(smoothed - exact, axis=-1)
    assert error.mean() < 0.005  # measured 3.7 mm (the old defaults: 18 mm)
    assert error[:12].max() < 0.01  # no start-up transient
    noisy = trace_from_motion(data.skeleton, world, times, offsets=offsets, noise=0.003,
                              rotation_noise=0.01, rng=np.random.default_rng(0))  # fmt: skip
    raw, filtered = _jerk(noisy.positions[:, 1:]), _jerk(smooth_trace(noisy).positions[:, 1:])
    assert filtered < 0.6 * raw  # measured 0.43x


def test_derivative_starts_on_its_first_value() -> None:
    # a ramp from the first sample: the derivative filter starts on the first derivative, so
    # the cutoff is high at once and the lag never exceeds about the settled one
    times = np.arange(40) / 90.0
    ramp = 1.0 * times
    out = one_euro(ramp, times, min_cutoff=1.5, beta=40.0, d_cutoff=3.0)
    settled = latency(Smoothing(), speed=1.0, rate=90.0)
    assert (ramp - out)[1:].max() < 2.0 * settled


@pytest.mark.parametrize("speed", [0.0, 0.5, 1.0, 2.0])
def test_latency_is_the_settled_lag_of_a_ramp(speed: float) -> None:
    times = np.arange(900) / 90.0
    ramp = speed * times
    out = one_euro(ramp, times, min_cutoff=1.5, beta=40.0, d_cutoff=3.0)
    want = latency(Smoothing(), speed=speed, rate=90.0)
    if speed > 0:
        assert (ramp[-1] - out[-1]) / speed == pytest.approx(want, rel=1e-6)
    else:
        assert want == pytest.approx(1.0 / (2.0 * np.pi * 1.5))


def test_latency_rejects() -> None:
    with pytest.raises(ValidationError, match="smoothing: expected Smoothing"):
        latency("fast")  # type: ignore[arg-type]
