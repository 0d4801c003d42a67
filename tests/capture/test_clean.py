"""Array-level cleaning filters against scipy run channel by channel, closed-form gains and
exact polynomials; the quaternion forms on noisy constant-rate rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from armatura.capture.clean import (
    butterworth,
    butterworth_quat,
    savitzky_golay,
    savitzky_golay_quat,
    sign_continuous,
)
from armatura.errors import ValidationError
from armatura.math import quat

RATE = 120.0


def test_butterworth_matches_scipy_channel_by_channel() -> None:
    x = np.random.default_rng(0).normal(size=(300, 4, 3))
    out = butterworth(x, RATE, cutoff=6.0, order=4)
    sos = signal.butter(4, 6.0, fs=RATE, output="sos")
    for j in range(4):
        for k in range(3):
            np.testing.assert_allclose(out[:, j, k], signal.sosfiltfilt(sos, x[:, j, k]),
                                       atol=1e-12)  # fmt: skip


def test_butterworth_takes_times() -> None:
    x = np.random.default_rng(1).normal(size=(100, 2))
    t = 0.5 + np.arange(100) / RATE
    np.testing.assert_allclose(
        butterworth(x, t, cutoff=10.0), butterworth(x, RATE, cutoff=10.0), atol=1e-12
    )


@pytest.mark.parametrize("ratio", [0.5, 1.0, 2.0])
def test_butterworth_gain_is_the_closed_form(ratio: float) -> None:
    cutoff, order = 5.0, 4
    f = ratio * cutoff
    t = np.arange(int(40 * RATE)) / RATE
    out = butterworth(np.sin(2 * np.pi * f * t), RATE, cutoff=cutoff, order=order)
    middle = slice(t.size // 4, 3 * t.size // 4)
    gain = np.max(np.abs(out[middle]))
    # the digital Butterworth (bilinear transform): the analog gain at the warped frequency
    warped = np.tan(np.pi * f / RATE) / np.tan(np.pi * cutoff / RATE)
    assert gain == pytest.approx(1.0 / (1.0 + warped ** (2 * order)), rel=1e-3)


def test_butterworth_has_zero_phase() -> None:
    t = np.arange(600) / RATE
    x = np.sin(2 * np.pi * 0.7 * t) + 0.3 * np.cos(2 * np.pi * 1.3 * t)
    out = butterworth(x, RATE, cutoff=6.0)
    assert np.max(np.abs(out - x)[30:-30]) < 1e-3  # no lag: a lag of one frame is 0.05
    bump = np.exp(-0.5 * ((t - t[300]) / 0.05) ** 2)  # wider than the cutoff's period
    smooth = butterworth(bump, RATE, cutoff=6.0)
    np.testing.assert_allclose(smooth[300:], smooth[300::-1][:300], atol=1e-12)  # symmetric
    assert int(np.argmax(smooth)) == 300


def test_savitzky_golay_keeps_a_polynomial_of_its_order() -> None:
    t = np.arange(200) / RATE
    x = np.stack([1 - 2 * t + 3 * t**2 - 0.5 * t**3, 4 * t**3 + t], axis=-1)
    np.testing.assert_allclose(savitzky_golay(x, RATE, window=0.2, order=3), x, atol=1e-9)
    assert np.max(np.abs(savitzky_golay(x, RATE, window=0.2, order=2) - x)) > 1e-6


def test_savitzky_golay_matches_scipy() -> None:
    x = np.random.default_rng(2).normal(size=(150, 5))
    out = savitzky_golay(x, RATE, window=0.1, order=3)  # 12 samples -> 13
    for k in range(5):
        np.testing.assert_allclose(out[:, k], signal.savgol_filter(x[:, k], 13, 3), atol=1e-12)


def _spin(t: np.ndarray, rate: float, noise: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A constant-rate rotation about a tilted axis (truth) and the same with rotation noise."""
    axis = np.array([0.3, 1.0, -0.2]) / np.linalg.norm([0.3, 1.0, -0.2])
    truth = quat.multiply(quat.from_rotvec(rate * t[:, None] * axis), quat.from_rotvec([0.4, 0, 0]))
    jitter = np.random.default_rng(seed).normal(scale=noise, size=(t.size, 3))
    return truth, quat.multiply(quat.from_rotvec(jitter), truth)


def _rates(q: np.ndarray) -> np.ndarray:
    """Angular speed between consecutive frames (rad/s), a plain per-frame computation."""
    return quat.angle_between(q[:-1], q[1:]) * RATE


@pytest.mark.parametrize(
    "filt",
    [
        lambda q: butterworth_quat(q, RATE, cutoff=4.0),
        lambda q: savitzky_golay_quat(q, RATE, window=0.4, order=2),
    ],
    ids=["butterworth", "savgol"],
)
def test_quat_filter_recovers_a_constant_rate(filt) -> None:  # type: ignore[no-untyped-def]
    t = np.arange(int(6 * RATE)) / RATE
    omega = 2.0 * np.pi  # one turn a second: the capture turns six times
    truth, noisy = _spin(t, omega, np.radians(2.0), 0)
    out = filt(noisy)
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-12)
    middle = slice(20, -20)
    assert np.mean(_rates(out)[middle]) == pytest.approx(omega, rel=5e-3)
    assert np.std(_rates(out)[middle]) < 0.1 * np.std(_rates(noisy)[middle])
    error_in = quat.angle_between(noisy, truth)[middle]
    error_out = quat.angle_between(out, truth)[middle]
    assert np.sqrt(np.mean(error_out**2)) < 0.4 * np.sqrt(np.mean(error_in**2))


def test_quat_filter_ignores_sign_flips() -> None:
    t = np.arange(300) / RATE
    _, noisy = _spin(t, 3.0, 0.02, 1)
    flipped = noisy * np.where(np.random.default_rng(2).random(t.size) < 0.5, -1.0, 1.0)[:, None]
    a, b = butterworth_quat(noisy, RATE, cutoff=5.0), butterworth_quat(flipped, RATE, cutoff=5.0)
    assert np.max(quat.angle_between(a, b)) < 1e-9
    assert np.all(np.einsum("ti,ti->t", b[1:], b[:-1]) > 0)  # sign-continuous


def test_quat_filter_is_the_vector_filter_for_small_rotations_about_one_axis() -> None:
    x = np.random.default_rng(3).normal(scale=1e-4, size=300)
    q = quat.from_rotvec(x[:, None] * np.array([0.0, 0.0, 1.0]))
    out = quat.as_rotvec(butterworth_quat(q, RATE, cutoff=6.0))[:, 2]
    want = butterworth(x, RATE, cutoff=6.0)
    np.testing.assert_allclose(out[60:-60], want[60:-60], atol=1e-9)
    np.testing.assert_allclose(out, want, atol=1e-6)  # the reference's start-up at the ends


def test_quat_filter_is_invariant_to_fixed_rotations() -> None:
    t = np.arange(240) / RATE
    _, noisy = _spin(t, 2.0, 0.05, 4)
    g, h = quat.from_rotvec([0.3, -1.2, 2.0]), quat.from_rotvec([-2.5, 0.1, 0.7])
    a = quat.multiply(g, quat.multiply(butterworth_quat(noisy, RATE, cutoff=5.0), h))
    b = butterworth_quat(quat.multiply(g, quat.multiply(noisy, h)), RATE, cutoff=5.0)
    assert np.max(quat.angle_between(a, b)) < 1e-9


def test_quat_filter_batches_like_one_by_one() -> None:
    t = np.arange(200) / RATE
    many = np.stack([_spin(t, w, 0.03, s)[1] for s, w in enumerate((1.0, 4.0, -2.0))], axis=1)
    out = butterworth_quat(many, RATE, cutoff=5.0)
    for j in range(3):
        np.testing.assert_allclose(out[:, j], butterworth_quat(many[:, j], RATE, cutoff=5.0),
                                   atol=1e-12)  # fmt: skip


def test_sign_continuous() -> None:
    q = quat.from_rotvec(np.linspace(0, 5, 50)[:, None] * np.array([1.0, 0, 0]))
    flipped = q * np.where(np.arange(50) % 3 == 0, -1.0, 1.0)[:, None]
    out = sign_continuous(flipped)
    assert np.all(np.einsum("ti,ti->t", out[1:], out[:-1]) > 0)
    np.testing.assert_allclose(out, q * np.sign(flipped[0, 3] * q[0, 3]))


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: butterworth(np.zeros((50, 3)), 30.0, cutoff=15.0), "Nyquist"),
        (lambda: butterworth(np.zeros((50, 3)), 30.0, cutoff=-1.0), "cutoff"),
        (lambda: butterworth(np.zeros((50, 3)), 30.0, cutoff=5.0, order=0), "order"),
        (lambda: butterworth(np.zeros(1), 30.0, cutoff=5.0), "T >= 2"),
        (lambda: butterworth([0.0, np.nan, 1.0], 30.0, cutoff=5.0), "fill gaps"),
        (lambda: butterworth(np.zeros(4), [0, 0.1, 0.3, 0.4], cutoff=1.0), "evenly spaced"),
        (lambda: butterworth(np.zeros(4), [0, 0.1, 0.2], cutoff=1.0), "times: expected shape"),
        (lambda: savitzky_golay(np.zeros(50), 30.0, window=0.05, order=3), "more than order"),
        (lambda: savitzky_golay(np.zeros(10), 30.0, window=1.0, order=3), "samples given"),
        (lambda: butterworth_quat(np.zeros((10, 3)), 30.0, cutoff=5.0), "(..., 4)"),
        (lambda: butterworth_quat(np.zeros((10, 4)), 30.0, cutoff=5.0), "zero quaternion"),
    ],
)
def test_bad_input(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValidationError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()
