"""Head-tracker fusion (``armatura.capture.fusion``) against closed forms and scipy: a constant
rate integrates exactly, a static IMU's tilt converges to gravity's, a known gyro bias is
learnt and removed, 60 s of looking around with bias, drift, noise and a magnetic disturbance
stays under 2 degrees, and prediction lowers the error at 20 and 50 ms latency."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.capture.fusion import (
    FusionSettings,
    fuse,
    initial_orientation,
    latency_error,
    predict,
)
from armatura.capture.imu import GRAVITY, ImuReadings, magnetic_field
from armatura.capture.imu_sim import ImuErrors, simulate_imu
from armatura.errors import ValidationError

RATE = 500.0
FIELD = magnetic_field()


def _readings(rotations: Rotation, times: np.ndarray, gyro: np.ndarray) -> ImuReadings:
    """Perfect readings written from scipy rotations: up and the field in the body."""
    up = -GRAVITY
    accel = rotations.inv().apply(up)
    magnet = rotations.inv().apply(FIELD)
    return ImuReadings(times, gyro, accel, magnet)


def _angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Degrees between rotations (x, y, z, w), by scipy."""
    return np.degrees((Rotation.from_quat(a).inv() * Rotation.from_quat(b)).magnitude())


def looking_around(seconds: float = 60.0, rate: float = RATE) -> tuple[np.ndarray, np.ndarray]:
    """A seated user looking around: yaw +-75 deg, pitch +-20, roll +-10, incommensurate."""
    t = np.arange(int(seconds * rate) + 1) / rate
    yaw = 1.0 * np.sin(0.5 * t) + 0.3 * np.sin(1.7 * t)
    pitch = 0.35 * np.sin(0.9 * t + 1.0)
    roll = 0.17 * np.sin(1.3 * t + 2.0)
    q = Rotation.from_euler("YXZ", np.stack([yaw, pitch, roll], axis=-1)).as_quat()
    return t, q


def test_constant_rate_integrates_exactly() -> None:
    rate = np.array([0.4, -1.1, 0.7])
    times = np.arange(2001) / RATE
    start = Rotation.from_euler("xyz", [0.3, -0.5, 1.2])
    truth = start * Rotation.from_rotvec(np.outer(times, rate))  # body-frame constant rate
    readings = _readings(truth, times, np.broadcast_to(rate, (times.size, 3)))
    got = fuse(readings, initial=start.as_quat())
    assert _angles(got.rotations, truth.as_quat()).max() < 1e-8
    assert np.abs(got.bias).max() < 1e-10
    no_corrections = FusionSettings(tilt_gain=0, yaw_gain=0, bias_gain=0)
    alone = fuse(readings, initial=start.as_quat(), settings=no_corrections)
    assert _angles(alone.rotations, truth.as_quat()).max() < 1e-8


def test_static_tilt_converges_to_gravity() -> None:
    times = np.arange(int(60 * RATE) + 1) / RATE
    held = Rotation.from_euler("xyz", [0.4, 0.9, -0.3])
    truth = Rotation.from_quat(np.tile(held.as_quat(), (times.size, 1)))
    readings = _readings(truth, times, np.zeros((times.size, 3)))
    wrong = (Rotation.from_rotvec([0.5, 0.0, 0.2]) * held).as_quat()  # 31 degrees off
    got = fuse(readings, initial=wrong)
    up_in_body = Rotation.from_quat(got.rotations[-1]).inv().apply([0.0, 1.0, 0.0])
    gravity_up = readings.accel[-1] / np.linalg.norm(readings.accel[-1])
    assert np.degrees(np.arccos(np.clip(up_in_body @ gravity_up, -1, 1))) < 0.01
    assert _angles(got.rotations[-1], held.as_quat()) < 0.01  # yaw too, from the field
    assert _angles(got.rotations, truth.as_quat())[0] > 30
    # without the bias integral (which the wrong start excites, and which then rings) the
    # error falls every second, and is a twentieth after 10 s
    plain = fuse(readings, initial=wrong, settings=FusionSettings(bias_gain=0))
    error = _angles(plain.rotations, truth.as_quat())[:: int(RATE)]
    assert np.all(np.diff(error[:20]) < 0) and error[10] < error[0] / 20


def test_known_bias_is_removed() -> None:
    bias = np.array([0.02, -0.015, 0.01])  # rad/s, 1.1 deg/s on x
    times = np.arange(int(90 * RATE) + 1) / RATE
    held = Rotation.from_euler("xyz", [0.2, -1.0, 0.1])
    truth = Rotation.from_quat(np.tile(held.as_quat(), (times.size, 1)))
    readings = _readings(truth, times, np.tile(bias, (times.size, 1)))
    got = fuse(readings)
    np.testing.assert_allclose(got.bias[-1], bias, atol=1e-5)
    np.testing.assert_allclose(got.rates[-1], 0.0, atol=1e-5)
    assert _angles(got.rotations[-1], held.as_quat()) < 0.01
    unlearnt = fuse(readings, settings=FusionSettings(bias_gain=0))
    assert _angles(unlearnt.rotations[-1], held.as_quat()) > 1.0  # proportional only lags


def test_initial_orientation_is_triad() -> None:
    held = Rotation.from_euler("zyx", [[0.3, 2.0, -0.4], [-1.0, 0.1, 0.2]])
    got = initial_orientation(held.inv().apply(-GRAVITY), held.inv().apply(FIELD))
    assert _angles(got, held.as_quat()).max() < 1e-9


def test_sixty_seconds_with_gyro_bias_under_two_degrees() -> None:
    times, truth = looking_around()
    readings = simulate_imu(times, truth, errors=ImuErrors(), rng=np.random.default_rng(3))
    got = fuse(readings)
    error = np.degrees(latency_error(times, got.rotations, truth))
    assert error.max() < 2.0
    assert np.sqrt(np.mean(error**2)) < 1.0
    disturbed = (times >= 30) & (times < 35)
    assert not got.yaw[disturbed].any() and got.yaw[~disturbed].mean() > 0.99
    for latency in (0.02, 0.05):
        late = np.degrees(latency_error(times, got.rotations, truth, latency))
        ahead = predict(got.rotations, got.rates, latency)
        early = np.degrees(latency_error(times, ahead, truth, latency))
        assert np.sqrt(np.mean(early**2)) < np.sqrt(np.mean(late**2))
    assert np.sqrt(np.mean(early**2)) < 0.5 * np.sqrt(np.mean(late**2))  # at 50 ms


def test_prediction_of_constant_rate_is_exact() -> None:
    rate = np.array([0.0, 2.0, 0.5])
    start = Rotation.from_euler("xyz", [0.1, 0.2, 0.3])
    got = predict(start.as_quat(), rate, 0.05)
    assert _angles(got, (start * Rotation.from_rotvec(rate * 0.05)).as_quat()) < 1e-9


def test_latency_error_against_shifted_truth() -> None:
    times, truth = looking_around(4.0)
    shift = 10  # samples: 20 ms at 500 Hz
    got = latency_error(times, truth, truth, shift / RATE)
    np.testing.assert_allclose(np.degrees(got), _angles(truth[:-shift], truth[shift:]), atol=1e-6)


def test_headsets_fused_at_once_match_one_by_one() -> None:
    times, truth = looking_around(3.0)
    rng = np.random.default_rng(5)
    readings = simulate_imu(times, np.stack([truth, truth[::-1]]), rng=rng)
    both = fuse(readings)
    for n in range(2):
        one = ImuReadings(times, readings.gyro[n], readings.accel[n], readings.magnet[n])
        alone = fuse(one)
        np.testing.assert_allclose(both.rotations[n], alone.rotations, atol=1e-12)
        np.testing.assert_allclose(both.bias[n], alone.bias, atol=1e-12)


def test_fuse_rejects_bad_input() -> None:
    times, truth = looking_around(1.0)
    readings = simulate_imu(times, truth, rng=np.random.default_rng(0))
    with pytest.raises(ValidationError, match="readings: expected ImuReadings"):
        fuse(times)  # type: ignore[arg-type]
    with pytest.raises(ValidationError, match="tilt_gain: expected a number >= 0"):
        FusionSettings(tilt_gain=-1)
    with pytest.raises(ValidationError, match="field: expected a field with a horizontal part"):
        FusionSettings(field=[0.0, -50.0, 0.0])
    with pytest.raises(ValidationError, match=r"initial: expected shape \(\.\.\., 4\)"):
        fuse(readings, initial=[0, 0, 1])
    with pytest.raises(ValidationError, match="latency: expected a number >= 0"):
        predict(truth, readings.gyro, -0.02)
    with pytest.raises(ValidationError, match="gyro: expected shape"):
        ImuReadings(times, readings.gyro[:-1], readings.accel, readings.magnet)
    with pytest.raises(ValidationError, match="times: expected finite, strictly increasing"):
        ImuReadings(times[::-1], readings.gyro, readings.accel, readings.magnet)
    with pytest.raises(ValidationError, match="accel: expected finite numbers"):
        ImuReadings(times, readings.gyro, readings.accel * np.nan, readings.magnet)


def test_fast_loop_matches_the_quaternion_array_loop() -> None:
    times, truth = looking_around(4.0)
    readings = simulate_imu(times, np.stack([truth, truth[::-1]]), rng=np.random.default_rng(7))
    for case in (readings, ImuReadings(times, readings.gyro[0], readings.accel[0],
                                       readings.magnet[0])):  # fmt: skip
        fast, plain = fuse(case), fuse(case, reference=True)
        np.testing.assert_allclose(fast.rotations, plain.rotations, atol=1e-12)
        np.testing.assert_allclose(fast.bias, plain.bias, atol=1e-12)
        np.testing.assert_array_equal(fast.yaw, plain.yaw)
        assert fast.yaw[..., 1:].mean() > 0.5  # the disturbance is after 30 s
