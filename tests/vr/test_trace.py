"""The Trace type: validation, the device view, the sample rate, and resampling.

Resampling is checked against numpy's ``interp`` (positions) and scipy's ``Slerp`` (rotations),
and the validity rules against hand-worked cases.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation, Slerp

from armatura.errors import ArmaturaWarning, ValidationError
from armatura.vr.trace import DEVICES, Trace, device_index, evaluate, resample


def random_trace(count: int = 20, seed: int = 0, *, gaps: bool = False) -> Trace:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.005, 0.02, count))
    positions = rng.normal(size=(count, 3, 3))
    rotations = Rotation.random(count * 3, random_state=seed).as_quat().reshape(count, 3, 4)
    valid = np.ones((count, 3), dtype=bool)
    if gaps:
        valid = rng.uniform(size=(count, 3)) > 0.3
        positions[~valid] = np.nan
        rotations[~valid] = np.nan
    return Trace(times, positions, rotations, valid)


def parts(count: int = 4) -> dict[str, np.ndarray]:
    return {
        "times": np.arange(count) / 90.0,
        "positions": np.zeros((count, 3, 3)),
        "rotations": np.tile([0.0, 0.0, 0.0, 1.0], (count, 3, 1)),
        "valid": np.ones((count, 3), dtype=bool),
    }


def test_devices_order() -> None:
    assert DEVICES == ("head", "left", "right")
    assert [device_index(d) for d in DEVICES] == [0, 1, 2]


def test_trace_copies_its_arrays() -> None:
    p = parts()
    trace = Trace(**p)
    p["positions"][0, 0, 0] = 5.0
    assert trace.positions[0, 0, 0] == 0.0


def test_trace_wrong_positions_shape() -> None:
    p = parts()
    p["positions"] = np.zeros((4, 2, 3))
    with pytest.raises(ValidationError, match=r"positions: expected shape \(4, 3, 3\)"):
        Trace(**p)


def test_trace_wrong_rotations_shape() -> None:
    p = parts()
    p["rotations"] = np.zeros((4, 3, 3))
    with pytest.raises(ValidationError, match="rotations: expected shape"):
        Trace(**p)


def test_trace_valid_not_bool() -> None:
    p = parts()
    p["valid"] = np.ones((4, 3))
    with pytest.raises(ValidationError, match="valid: expected a bool array"):
        Trace(**p)


def test_trace_valid_wrong_shape() -> None:
    p = parts()
    p["valid"] = np.ones((4, 2), dtype=bool)
    with pytest.raises(ValidationError, match=r"valid: expected shape \(4, 3\)"):
        Trace(**p)


def test_trace_empty() -> None:
    p = parts(0)
    with pytest.raises(ValidationError, match="non-empty"):
        Trace(**p)


def test_trace_times_not_increasing() -> None:
    p = parts()
    p["times"] = np.array([0.0, 0.1, 0.1, 0.2])
    with pytest.raises(ValidationError, match=r"sample 2 .* not after sample 1"):
        Trace(**p)


def test_trace_times_nan() -> None:
    p = parts()
    p["times"] = np.array([0.0, np.nan, 0.2, 0.3])
    with pytest.raises(ValidationError, match="expected a finite number"):
        Trace(**p)


def test_trace_nan_where_valid() -> None:
    p = parts()
    p["positions"][2, 1] = np.nan
    with pytest.raises(ValidationError, match="positions: sample 2 of left"):
        Trace(**p)


def test_trace_nan_where_invalid_is_fine() -> None:
    p = parts()
    p["positions"][2, 1] = np.nan
    p["rotations"][2, 1] = np.nan
    p["valid"][2, 1] = False
    assert not Trace(**p).valid[2, 1]


def test_trace_zero_quaternion() -> None:
    p = parts()
    p["rotations"][1, 2] = 0.0
    with pytest.raises(ValidationError, match="sample 1 of right is a zero quaternion"):
        Trace(**p)


def test_trace_renormalizes_with_a_warning() -> None:
    p = parts()
    p["rotations"][3, 0] = [0.0, 0.0, 2.0, 2.0]
    with pytest.warns(ArmaturaWarning, match="renormalized"):
        trace = Trace(**p)
    np.testing.assert_allclose(trace.rotations[3, 0], [0.0, 0.0, 0.5**0.5, 0.5**0.5])


def test_trace_tiny_norm_error_is_silent() -> None:
    p = parts()
    p["rotations"][0, 0] = [0.0, 0.0, 0.0, 1.0 + 1e-9]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Trace(**p)


def test_device_view() -> None:
    trace = random_trace(gaps=True)
    positions, rotations, valid = trace.device("left")
    np.testing.assert_array_equal(positions, trace.positions[:, 1])
    np.testing.assert_array_equal(rotations, trace.rotations[:, 1])
    np.testing.assert_array_equal(valid, trace.valid[:, 1])


def test_device_unknown() -> None:
    with pytest.raises(ValidationError, match="expected one of head, left, right, got 'hip'"):
        random_trace().device("hip")


def test_fps_is_the_median_rate() -> None:
    p = parts(6)
    p["times"] = np.array([0.0, 0.01, 0.02, 0.5, 0.51, 0.52])  # one long gap
    trace = Trace(**p)
    assert trace.fps == pytest.approx(100.0)
    assert len(trace) == trace.frame_count == 6
    assert trace.duration == pytest.approx(0.52)


def test_fps_single_sample() -> None:
    with pytest.raises(ValidationError, match="at least 2 samples"):
        _ = Trace(**parts(1)).fps


def test_resample_against_numpy_and_scipy() -> None:
    trace = random_trace(30)
    query = np.linspace(trace.times[0], trace.times[-1], 77)
    out = resample(trace, query)
    for d in range(3):
        for axis in range(3):
            expected = np.interp(query, trace.times, trace.positions[:, d, axis])
            np.testing.assert_allclose(out.positions[:, d, axis], expected, atol=1e-12)
        slerp = Slerp(trace.times, Rotation.from_quat(trace.rotations[:, d]))
        error = (slerp(query).inv() * Rotation.from_quat(out.rotations[:, d])).magnitude()
        assert error.max() < 1e-9
    assert out.valid.all()


def test_resample_holds_the_ends() -> None:
    trace = random_trace(5)
    out = resample(trace, np.array([trace.times[0] - 1.0, trace.times[-1] + 1.0]))
    np.testing.assert_array_equal(out.positions[0], trace.positions[0])
    np.testing.assert_array_equal(out.positions[1], trace.positions[-1])


def test_resample_gap_rules() -> None:
    p = parts(4)
    p["positions"][:, 1] = np.arange(4)[:, None] * 1.0
    p["valid"][2, 1] = False
    p["positions"][2, 1] = np.nan
    trace = Trace(**p)
    t = trace.times
    query = np.array([t[0], (t[0] + t[1]) / 2, t[1], (t[1] + t[2]) / 2, t[2], t[3]])
    out = resample(trace, query)
    np.testing.assert_array_equal(out.valid[:, 1], [True, True, True, False, False, True])
    np.testing.assert_allclose(out.positions[[0, 1, 2, 5], 1, 0], [0.0, 0.5, 1.0, 3.0])
    assert np.isnan(out.positions[3, 1]).all() and np.isnan(out.rotations[4, 1]).all()
    assert out.valid[:, [0, 2]].all()


def test_resample_single_sample_trace() -> None:
    trace = Trace(**parts(1))
    out = resample(trace, np.array([-1.0, 0.0, 2.0]))
    assert out.valid.all() and out.frame_count == 3


def test_resample_times_not_increasing() -> None:
    with pytest.raises(ValidationError, match="times"):
        resample(random_trace(), np.array([0.2, 0.1]))


def test_resample_not_a_trace() -> None:
    with pytest.raises(ValidationError, match="trace: expected a Trace"):
        resample(parts(), np.array([0.0]))  # type: ignore[arg-type]


def test_evaluate_nan_time() -> None:
    with pytest.raises(ValidationError, match="finite"):
        evaluate(random_trace(), np.array([np.nan]))


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.integers(0, 2**32 - 1))
def test_resample_at_own_times_is_identity(count: int, seed: int) -> None:
    trace = random_trace(count, seed % 1000, gaps=True)
    out = resample(trace, trace.times)
    np.testing.assert_array_equal(out.valid, trace.valid)
    np.testing.assert_array_equal(out.positions[out.valid], trace.positions[trace.valid])
    np.testing.assert_allclose(out.rotations[out.valid], trace.rotations[trace.valid], atol=1e-15)
