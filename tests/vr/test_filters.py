"""The 1€ filter against a plain transcription of the paper's pseudo-code, closed forms for the
exponential low-pass it reduces to, and measured noise reduction and lag."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.vr.filters import latency_estimate, one_euro, one_euro_quat


class LowPass:
    """The paper's LowPassFilter: hatx = alpha * x + (1 - alpha) * hatxprev."""

    def __init__(self) -> None:
        self.first = True
        self.hatxprev = 0.0
        self.xprev = 0.0

    def filter(self, x: float, alpha: float) -> float:
        hatx = x if self.first else alpha * x + (1.0 - alpha) * self.hatxprev
        self.first = False
        self.xprev, self.hatxprev = x, hatx
        return hatx


def alpha(rate: float, cutoff: float) -> float:
    tau = 1.0 / (2.0 * math.pi * cutoff)
    te = 1.0 / rate
    return 1.0 / (1.0 + tau / te)


def reference(
    xs: list[float],
    ts: list[float],
    mincutoff: float,
    beta: float,
    dcutoff: float,
    derivative: str = "filtered",
) -> list[float]:
    """OneEuroFilter(x, rate, mincutoff, beta, dcutoff) of the CHI 2012 paper, one scalar, with
    its derivative filter started on the first derivative (the second sample) instead of on a
    zero fed at the first sample (armatura's start-up fix: a hand already moving when tracking
    starts is not held back by the derivative filter's own lag)."""
    xfilt, dxfilt = LowPass(), LowPass()
    out = []
    last = None
    for x, t in zip(xs, ts, strict=True):
        if last is None:
            rate, edx = 1.0, 0.0  # the derivative filter starts on its first value (below)
        else:
            rate = 1.0 / (t - last)
            previous = xfilt.hatxprev if derivative == "filtered" else xfilt.xprev
            dx = (x - previous) * rate
            edx = dxfilt.filter(dx, alpha(rate, dcutoff))
        last = t
        cutoff = mincutoff + beta * abs(edx)
        out.append(xfilt.filter(x, alpha(rate, cutoff)))
    return out


def irregular_times(count: int, rng: np.random.Generator) -> np.ndarray:
    return np.cumsum(rng.uniform(0.005, 0.02, count))


@pytest.mark.parametrize("derivative", ["filtered", "raw"])
def test_matches_the_paper_pseudo_code(derivative: str) -> None:
    rng = np.random.default_rng(0)
    times = irregular_times(300, rng)
    values = np.cumsum(rng.normal(size=(300, 2, 3)), axis=0) * 0.05
    out = one_euro(values, times, min_cutoff=0.8, beta=0.4, d_cutoff=1.3, derivative=derivative)  # type: ignore[arg-type]
    for i in range(2):
        for j in range(3):
            expected = reference(
                values[:, i, j].tolist(), times.tolist(), 0.8, 0.4, 1.3, derivative
            )
            np.testing.assert_allclose(out[:, i, j], expected, atol=1e-12, rtol=0)


@settings(max_examples=30, deadline=None)
@given(
    st.integers(1, 60),
    st.floats(0.1, 10.0),
    st.floats(0.0, 5.0),
    st.floats(0.1, 10.0),
    st.integers(0, 1000),
)
def test_matches_the_paper_property(
    count: int, min_cutoff: float, beta: float, d_cutoff: float, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    times = irregular_times(count, rng)
    values = rng.normal(size=count)
    out = one_euro(values, times, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)
    expected = reference(values.tolist(), times.tolist(), min_cutoff, beta, d_cutoff)
    np.testing.assert_allclose(out, expected, atol=1e-12, rtol=0)


def test_beta_zero_step_response_is_exponential() -> None:
    rate, cutoff = 90.0, 2.0
    times = np.arange(200) / rate
    step = np.where(np.arange(200) >= 1, 1.0, 0.0)
    out = one_euro(step, times, min_cutoff=cutoff, beta=0.0)
    a = 1.0 / (1.0 + (1.0 / (2 * np.pi * cutoff)) * rate)
    n = np.arange(200)
    np.testing.assert_allclose(out, 1.0 - (1.0 - a) ** n, atol=1e-14)


def test_noise_reduction_on_a_sine() -> None:
    rng = np.random.default_rng(1)
    times = np.arange(900) / 90.0
    clean = 0.2 * np.sin(2 * np.pi * 0.25 * times)
    noisy = clean + rng.normal(0.0, 0.005, times.size)
    smooth = one_euro(noisy, times)
    jitter = smooth - one_euro(clean, times)  # the noise that gets through the filter
    assert jitter[90:].std() < 0.005 / 4


@pytest.mark.parametrize("derivative", ["filtered", "raw"])
def test_lag_at_rest_matches_the_estimate(derivative: str) -> None:
    times = np.arange(1800) / 90.0
    speed = 0.01  # 1 cm/s: slow motion
    out = one_euro(speed * times, times, derivative=derivative)  # type: ignore[arg-type]
    lag = (speed * times[-1] - out[-1]) / speed
    estimate = latency_estimate(1.0, beta=0.007, speed=speed, rate=90.0, derivative=derivative)  # type: ignore[arg-type]
    assert lag == pytest.approx(estimate, rel=0.01)  # measured 0.15898 s vs 0.15898 s
    assert lag == pytest.approx(1.0 / (2 * np.pi), rel=0.2)  # about 160 ms at 1 Hz


@pytest.mark.parametrize("derivative", ["filtered", "raw"])
def test_lag_shrinks_when_moving(derivative: str) -> None:
    times = np.arange(1800) / 90.0
    speed, beta = 1.0, 0.5
    out = one_euro(speed * times, times, beta=beta, derivative=derivative)  # type: ignore[arg-type]
    lag = (speed * times[-1] - out[-1]) / speed
    estimate = latency_estimate(1.0, beta=beta, speed=speed, rate=90.0, derivative=derivative)  # type: ignore[arg-type]
    assert lag == pytest.approx(estimate, rel=0.01)
    assert lag < 0.75 / (2 * np.pi)


def test_latency_estimate_closed_form() -> None:
    assert latency_estimate(1.0) == pytest.approx(0.15915494309189535)
    assert latency_estimate(2.0, beta=1.0, speed=-1.0, derivative="raw") == pytest.approx(
        1 / (6 * np.pi)
    )


def test_latency_estimate_needs_rate() -> None:
    with pytest.raises(ValidationError, match="rate"):
        latency_estimate(1.0, beta=0.1, speed=1.0)


def test_invalid_samples_hold_and_restart() -> None:
    rng = np.random.default_rng(2)
    times = np.arange(100) / 90.0
    values = np.cumsum(rng.normal(size=(100, 2)), axis=0)
    valid = np.ones((100, 2), dtype=bool)
    valid[30:50, 0] = False
    values[30:50, 0] = np.nan
    out = one_euro(values, times, valid=valid, beta=0.3)
    np.testing.assert_array_equal(out[30:50, 0], out[29, 0])  # held through the gap
    assert out[50, 0] == values[50, 0]  # a clean restart takes the sample
    again = reference(values[50:, 0].tolist(), times[50:].tolist(), 1.0, 0.3, 1.0)
    np.testing.assert_allclose(out[50:, 0], again, atol=1e-12)
    first = reference(values[:, 1].tolist(), times.tolist(), 1.0, 0.3, 1.0)
    np.testing.assert_allclose(out[:, 1], first, atol=1e-12)  # the other channel is untouched


def test_invalid_at_the_start_is_nan() -> None:
    times = np.arange(5) / 90.0
    valid = np.array([False, False, True, True, True])
    out = one_euro(np.arange(5.0), times, valid=valid)
    assert np.isnan(out[:2]).all() and out[2] == 2.0


def test_valid_broadcasts_over_trailing_axes() -> None:
    times = np.arange(10) / 90.0
    values = np.ones((10, 3, 3))
    valid = np.ones((10, 3), dtype=bool)
    valid[4, 1] = False
    values[4, 1] = np.nan
    out = one_euro(values, times, valid=valid)
    np.testing.assert_allclose(out, 1.0)


def test_quaternion_fixed_axis_equals_the_scalar_filter() -> None:
    rng = np.random.default_rng(3)
    times = irregular_times(400, rng)
    angle = np.cumsum(rng.normal(0.0, 0.05, 400))
    axis = np.array([0.36, 0.48, 0.8])
    q = Rotation.from_rotvec(angle[:, None] * axis).as_quat()
    for derivative in ("filtered", "raw"):
        out = one_euro_quat(q, times, beta=0.2, derivative=derivative)  # type: ignore[arg-type]
        expected = reference(angle.tolist(), times.tolist(), 1.0, 0.2, 1.0, derivative)
        got = Rotation.from_quat(out)
        error = (got.inv() * Rotation.from_rotvec(np.array(expected)[:, None] * axis)).magnitude()
        assert error.max() < 1e-9


def test_quaternion_output_unit_and_continuous() -> None:
    rng = np.random.default_rng(4)
    times = np.arange(500) / 90.0
    motion = Rotation.from_rotvec(np.cumsum(rng.normal(0.0, 0.05, (500, 2, 3)), axis=0))
    q = motion.as_quat()
    flipped = q * rng.choice([-1.0, 1.0], size=(500, 2, 1))  # the same rotations, random signs
    out = one_euro_quat(flipped, times)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)
    assert np.einsum("tbi,tbi->tb", out[1:], out[:-1]).min() > 0.9
    same = one_euro_quat(q, times)
    error = Rotation.from_quat(same.reshape(-1, 4)).inv() * Rotation.from_quat(out.reshape(-1, 4))
    assert error.magnitude().max() < 1e-9


def test_quaternion_gap_holds_and_restarts_on_the_same_side() -> None:
    times = np.arange(60) / 90.0
    q = Rotation.from_rotvec(np.linspace(0, 1, 60)[:, None] * [0.0, 1.0, 0.0]).as_quat()
    q[40:] *= -1.0  # the sample after the gap comes in the other hemisphere
    valid = np.ones(60, dtype=bool)
    valid[20:40] = False
    q[20:40] = np.nan
    out = one_euro_quat(q, times, valid=valid)
    np.testing.assert_array_equal(out[20:40], np.broadcast_to(out[19], (20, 4)))
    np.testing.assert_allclose(out[40], -q[40], atol=1e-15)  # the sample, on the held side
    assert np.dot(out[40], out[39]) > 0


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"min_cutoff": 0.0}, "min_cutoff: expected a positive number"),
        ({"d_cutoff": -1.0}, "d_cutoff: expected a positive number"),
        ({"beta": -0.1}, "beta: expected a non-negative number"),
        ({"beta": np.inf}, "beta: expected a non-negative number"),
        ({"derivative": "central"}, "derivative: expected 'filtered' or 'raw'"),
        ({"valid": np.ones(10)}, "valid: expected a bool array"),
        ({"valid": np.ones((10, 4), dtype=bool)}, "valid: expected a bool array"),
    ],
)
def test_bad_options(options: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        one_euro(np.zeros((10, 3)), np.arange(10.0), **options)


def test_times_not_increasing() -> None:
    with pytest.raises(ValidationError, match="strictly increasing"):
        one_euro(np.zeros(3), np.array([0.0, 0.1, 0.1]))


def test_times_wrong_length() -> None:
    with pytest.raises(ValidationError, match="times: expected shape"):
        one_euro(np.zeros(3), np.arange(4.0))


def test_nan_without_valid() -> None:
    with pytest.raises(ValidationError, match="mark gaps with valid="):
        one_euro(np.array([0.0, np.nan]), np.arange(2.0))


def test_nan_where_valid() -> None:
    with pytest.raises(ValidationError, match="finite numbers where valid"):
        one_euro(np.array([0.0, np.nan]), np.arange(2.0), valid=np.array([True, True]))


def test_quaternion_zero() -> None:
    with pytest.raises(ValidationError, match="zero quaternion"):
        one_euro_quat(np.zeros((3, 4)), np.arange(3.0))


def test_quaternion_wrong_shape() -> None:
    with pytest.raises(ValidationError, match=r"q: expected shape \(\.\.\., 4\)"):
        one_euro_quat(np.zeros((3, 3)), np.arange(3.0))


def test_single_sample() -> None:
    np.testing.assert_array_equal(one_euro(np.array([[2.0, 3.0]]), np.array([0.0])), [[2.0, 3.0]])
