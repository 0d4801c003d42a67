"""The IMU simulator against scipy, the shared captures' head motion (60 s, played back and
forth), and Madgwick's filter (the ``ahrs`` package) on the same readings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from test_imu_fusion import looking_around

from armatura.app.imu import capture_head
from armatura.capture.fusion import fuse, latency_error, predict
from armatura.capture.imu import GRAVITY, ImuReadings, magnetic_field
from armatura.capture.imu_sim import ImuErrors, head_motion, simulate_imu
from armatura.capture.madgwick import madgwick
from armatura.errors import ValidationError
from assets import TEST_DATA

CAPTURES = sorted((TEST_DATA / "bvh").glob("*.bvh"))


def quat_at(times: np.ndarray, q: np.ndarray, when: float) -> np.ndarray:
    """The sample of ``q`` nearest ``when``."""
    return q[int(np.argmin(np.abs(times - when)))]


def _rms_degrees(radians: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(np.degrees(radians) ** 2, axis=-1))


def test_magnetic_field_inclination() -> None:
    field = magnetic_field(np.radians(60.0), 50.0)
    np.testing.assert_allclose(field, [0.0, -50 * np.sin(np.pi / 3), -25.0], atol=1e-12)
    with pytest.raises(ValidationError, match="inclination: expected radians"):
        magnetic_field(2.0)


def test_perfect_readings_match_scipy() -> None:
    times, truth = looking_around(2.0)
    accel = np.random.default_rng(0).normal(size=(times.size, 3))
    got = simulate_imu(times, truth, accel, errors=ImuErrors.none())
    rotations = Rotation.from_quat(truth)
    dt = np.diff(times)[:, None]
    rates = (rotations[:-1].inv() * rotations[1:]).as_rotvec() / dt
    np.testing.assert_allclose(got.gyro[:-1], rates, atol=1e-9)
    np.testing.assert_allclose(got.gyro[-1], rates[-1], atol=1e-9)
    np.testing.assert_allclose(got.accel, rotations.inv().apply(accel - GRAVITY), atol=1e-9)
    np.testing.assert_allclose(got.magnet, rotations.inv().apply(magnetic_field()), atol=1e-9)


def test_errors_have_the_stated_sizes() -> None:
    times = np.arange(20001) / 500.0
    held = np.tile([0.0, 0.0, 0.0, 1.0], (times.size, 1))
    errors = ImuErrors(bias_drift=0.0, disturbance_start=10.0, disturbance_end=20.0)
    got = simulate_imu(times, held, errors=errors, rng=np.random.default_rng(1))
    np.testing.assert_allclose(got.gyro.mean(axis=0), errors.gyro_bias, atol=2e-4)
    np.testing.assert_allclose(got.gyro.std(axis=0), errors.gyro_noise, rtol=0.05)
    np.testing.assert_allclose(got.accel.std(axis=0), errors.accel_noise, rtol=0.05)
    on = (times >= 10) & (times < 20)
    shift = got.magnet[on].mean(axis=0) - got.magnet[~on].mean(axis=0)
    np.testing.assert_allclose(shift, errors.disturbance, atol=0.05)


def test_head_motion_ping_pong_never_jumps() -> None:
    _, times, rotations, positions = capture_head(CAPTURES[-1])
    t, q, accel = head_motion(times, rotations, positions, rate=200.0, duration=60.0)
    span = times[-1] - times[0]
    assert t[-1] == pytest.approx(60.0) and t.size == 12001 and accel.shape == (t.size, 3)
    steps = Rotation.from_quat(q[:-1]).inv() * Rotation.from_quat(q[1:])
    frame = Rotation.from_quat(rotations[:-1]).inv() * Rotation.from_quat(rotations[1:])
    assert steps.magnitude().max() <= frame.magnitude().max() + 1e-9  # no jump at the turns
    # played backward: at 2 span - 1 s the head is where it was at 1 s
    back = Rotation.from_quat(quat_at(t, q, 2 * span - 1.0))
    assert (back.inv() * Rotation.from_quat(quat_at(t, q, 1.0))).magnitude() < 1e-3


@pytest.fixture(scope="module")
def captures() -> tuple[np.ndarray, np.ndarray, ImuReadings]:
    """The four shared captures' heads, 60 s at 200 Hz each, as four headsets at once."""
    motions = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # Boxing_Toes.bvh's extra motion line
        for path in CAPTURES:
            _, times, rotations, positions = capture_head(path)
            motions.append(head_motion(times, rotations, positions, rate=200.0, duration=60.0))
    t = motions[0][0]
    truth = np.stack([m[1] for m in motions])
    accel = np.stack([m[2] for m in motions])
    return t, truth, simulate_imu(t, truth, accel, rng=np.random.default_rng(0))


def test_captures_fused_and_predicted(captures: tuple[np.ndarray, np.ndarray, ImuReadings]) -> None:
    times, truth, readings = captures
    got = fuse(readings)
    settled = times >= 2.0
    error = _rms_degrees(latency_error(times, got.rotations, truth)[:, settled])
    print("captures", [p.name for p in CAPTURES], "rms deg after 2 s", np.round(error, 2))
    assert np.all(error < 10.0)
    for latency in (0.02, 0.05):
        late = _rms_degrees(latency_error(times, got.rotations, truth, latency))
        ahead = predict(got.rotations, got.rates, latency)
        early = _rms_degrees(latency_error(times, ahead, truth, latency))
        print(f"{latency * 1000:g} ms: late {np.round(late, 2)}, predicted {np.round(early, 2)}")
        assert np.all(early < late)


def test_madgwick_frame_is_armaturas() -> None:
    times, truth = looking_around(5.0, 200.0)
    readings = simulate_imu(times, truth, errors=ImuErrors.none())
    got = madgwick(readings)
    assert np.degrees(latency_error(times, got, truth)).max() < 0.5
    wrong = np.array([0.0, 0.0, 0.0, 1.0])
    started = madgwick(readings, initial=wrong)  # its own update from our start
    first = Rotation.from_quat(truth[0]).magnitude()  # the angle from identity to the truth
    assert np.degrees(latency_error(times, started, truth))[0] == pytest.approx(
        np.degrees(first), abs=1e-9
    )


def test_against_madgwick_on_the_same_readings() -> None:
    """Report, don't require beating it: Madgwick learns no bias (a steady error) and trusts
    every magnetometer sample (the disturbance turns it); it needs no settling."""
    times, truth = looking_around(60.0, 200.0)
    readings = simulate_imu(times, truth, rng=np.random.default_rng(3))
    ours = np.degrees(latency_error(times, fuse(readings).rotations, truth))
    theirs = np.degrees(latency_error(times, madgwick(readings), truth))
    spans = {
        "0-10 s": times < 10,
        "10-30 s": (times >= 10) & (times < 30),
        "30-35 s (disturbed)": (times >= 30) & (times < 35),
        "35-60 s": times >= 35,
    }
    for name, span in spans.items():
        print(f"{name}: armatura {ours[span].mean():.2f} deg, Madgwick {theirs[span].mean():.2f}")
    disturbed = spans["30-35 s (disturbed)"]
    assert ours[disturbed].max() < theirs[disturbed].max()
    assert ours[spans["35-60 s"]].mean() < theirs[spans["35-60 s"]].mean()


def test_simulate_rejects_bad_input() -> None:
    times, truth = looking_around(1.0)
    with pytest.raises(ValidationError, match="rotations: expected shape"):
        simulate_imu(times, truth[:-1])
    with pytest.raises(ValidationError, match="accelerations: expected shape"):
        simulate_imu(times, truth, np.zeros((3, 3)))
    with pytest.raises(ValidationError, match="gyro_noise: expected a number >= 0"):
        ImuErrors(gyro_noise=-1.0)
    with pytest.raises(ValidationError, match="gyro_bias: expected 3 finite numbers"):
        ImuErrors(gyro_bias=[0.0, 1.0])
    with pytest.raises(ValidationError, match="duration: expected a positive finite number"):
        head_motion(times, truth, np.zeros((times.size, 3)), duration=0.0)
