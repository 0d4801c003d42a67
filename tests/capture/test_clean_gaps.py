"""Gap filling: a known smooth function through holes, long gaps and the ends left and
reported, markers with their own holes, rotations by slerp."""

from __future__ import annotations

import numpy as np
import pytest

from armatura.capture.clean_gaps import fill_gaps, fill_gaps_quat
from armatura.errors import ValidationError
from armatura.math import quat

RATE = 100.0
T = np.arange(400) / RATE


def _curve(t: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(2.0 * t), np.cos(1.3 * t) + 0.5 * t, 0.2 * t**2], axis=-1)


def test_fill_a_smooth_function_within_tolerance() -> None:
    truth = _curve(T)
    holed = truth.copy()
    holed[50:70] = np.nan  # 0.21 s bridged
    holed[200:205, 1] = np.nan  # one component lost: the sample is missing
    done = fill_gaps(holed, T, max_gap=0.3)
    assert not np.any(np.isnan(done.values)) and done.left == ()
    assert np.max(np.abs(done.values - truth)) < 1e-4
    np.testing.assert_array_equal(done.values[~np.isnan(holed).any(-1)],
                                  truth[~np.isnan(holed).any(-1)])  # fmt: skip
    assert done.filled.sum() == 25 and not done.missing.any()


def test_long_gaps_and_the_ends_are_left_and_reported() -> None:
    holed = _curve(T)
    holed[:5] = np.nan
    holed[100:180] = np.nan  # 0.81 s
    holed[300:303] = np.nan
    done = fill_gaps(holed, T, max_gap=0.5)
    assert np.all(np.isnan(done.values[100:180])) and np.all(np.isnan(done.values[:5]))
    assert not np.any(np.isnan(done.values[300:303]))
    first, long = done.left
    assert (first.first, first.last, np.isnan(first.start), first.end) == (0, 4, True, T[5])
    assert (long.first, long.last) == (100, 179)
    assert long.duration == pytest.approx(0.81)
    assert done.missing.sum() == 85


def test_markers_with_their_own_holes_match_one_spline_each() -> None:
    from scipy.interpolate import CubicSpline

    truth = np.stack([_curve(T + k) for k in range(4)], axis=1)  # (T, 4 markers, 3)
    valid = np.ones((T.size, 4), bool)
    valid[40:60, 0] = False
    valid[40:60, 2] = False  # same pattern as marker 0
    valid[100:110, 3] = False
    done = fill_gaps(np.where(valid[..., None], truth, 7.0), T, max_gap=0.25, valid=valid)
    for m in range(4):
        want = CubicSpline(T[valid[:, m]], truth[valid[:, m], m], axis=0)(T)
        np.testing.assert_allclose(done.values[:, m], want, atol=1e-12)
    np.testing.assert_array_equal(done.filled, ~valid)


def test_quaternion_gaps_are_slerped() -> None:
    rotvec = np.array([0.2, 1.0, -0.4]) * T[:, None] * 1.5
    truth = quat.from_rotvec(rotvec)  # constant rate: slerp is exact
    holed = truth.copy()
    holed[30:60] = np.nan
    holed[150:400] = np.nan
    done = fill_gaps_quat(holed, T, max_gap=0.5)
    assert np.max(quat.angle_between(done.values[30:60], truth[30:60])) < 1e-9
    assert np.all(np.isnan(done.values[150:])) and len(done.left) == 1
    np.testing.assert_allclose(np.linalg.norm(done.values[:150], axis=-1), 1.0)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: fill_gaps(np.zeros((5, 3)), np.arange(4.0), max_gap=1.0), "times"),
        (lambda: fill_gaps(np.zeros((5, 3)), [0, 1, 1, 2, 3], max_gap=1.0), "increasing"),
        (lambda: fill_gaps(np.zeros((5, 3)), np.arange(5.0), max_gap=-1.0), "max_gap"),
        (lambda: fill_gaps(np.zeros((5, 3)), np.arange(5.0), max_gap=1.0, valid=np.ones(4, bool)),
         "valid"),
        (lambda: fill_gaps_quat(np.zeros((5, 3)), np.arange(5.0), max_gap=1.0), "(..., 4)"),
    ],
)  # fmt: skip
def test_bad_input(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValidationError, match=message.replace("(", r"\(").replace(")", r"\)")):
        call()
