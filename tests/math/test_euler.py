"""armatura.math.euler against scipy's Rotation (an independent implementation) and closed forms."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.math import quat
from armatura.math.euler import as_euler, from_euler

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for strategies.py
from strategies import euler_angles, quats, unit_quats

TAIT_BRYAN = ["xyz", "xzy", "yxz", "yzx", "zxy", "zyx"]
PROPER = ["xyx", "xzx", "yxy", "yzy", "zxz", "zyz"]
ORDERS = TAIT_BRYAN + PROPER
CASES = [
    pytest.param(order, extrinsic, id=f"{order}-{'ext' if extrinsic else 'int'}")
    for order in ORDERS
    for extrinsic in (False, True)
]
TOL = 1e-12
# how close to gimbal lock (radians of middle angle) the outer angles stop being comparable at TOL
NEAR_LOCK = 1e-3
# the hypothesis tests draw the order too: all 24 cases are also covered one by one below
orders = st.sampled_from(ORDERS)
many = settings(max_examples=150, deadline=None)


def scipy_seq(order: str, extrinsic: bool) -> str:
    """scipy spells intrinsic orders in upper case and extrinsic ones in lower case."""
    return order.lower() if extrinsic else order.upper()


def scipy_as_euler(q: np.ndarray, order: str, extrinsic: bool) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        flat = Rotation.from_quat(q.reshape(-1, 4)).as_euler(scipy_seq(order, extrinsic))
    return flat.reshape((*q.shape[:-1], 3))


def scipy_from_euler(angles: np.ndarray, order: str, extrinsic: bool) -> np.ndarray:
    flat = Rotation.from_euler(scipy_seq(order, extrinsic), angles.reshape(-1, 3)).as_quat()
    return flat.reshape((*angles.shape[:-1], 4))


def assert_same_rotation(p: np.ndarray, q: np.ndarray, atol: float = TOL) -> None:
    """``p`` and ``q`` are the same rotations: equal quaternions up to sign."""
    p, q = np.broadcast_arrays(p, q)
    err = np.minimum(np.abs(p - q).max(axis=-1), np.abs(p + q).max(axis=-1))
    assert err.max(initial=0.0) <= atol, f"max error {err.max()}"


def angle_diff(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| modulo 2 pi, in [0, pi]."""
    return np.abs(np.remainder(a - b + np.pi, 2.0 * np.pi) - np.pi)


def lock_distance(angles: np.ndarray, order: str) -> np.ndarray:
    """How far the middle angle is from gimbal lock."""
    middle = angles[..., 1]
    if order[0] == order[2]:
        return np.minimum(middle, np.pi - middle)
    return np.pi / 2 - np.abs(middle)


def assert_in_range(angles: np.ndarray, order: str) -> None:
    outer = angles[..., [0, 2]]
    assert np.all(outer > -np.pi) and np.all(outer <= np.pi), outer
    middle = angles[..., 1]
    if order[0] == order[2]:
        assert np.all(middle >= 0.0) and np.all(middle <= np.pi), middle
    else:
        assert np.all(np.abs(middle) <= np.pi / 2), middle


def normalized(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


# --- from_euler ------------------------------------------------------------------------------


@many
@given(order=orders, extrinsic=st.booleans(), angles=euler_angles())
def test_from_euler_matches_scipy(order: str, extrinsic: bool, angles: np.ndarray) -> None:
    q = from_euler(angles, order, extrinsic=extrinsic)
    assert q.shape == (*angles.shape[:-1], 4)
    assert_same_rotation(q, scipy_from_euler(angles, order, extrinsic))
    assert np.all(q[..., 3] >= 0.0)  # docs/conventions.md: the representative with w >= 0


@pytest.mark.parametrize(("order", "extrinsic"), CASES)
def test_matches_scipy_large_batch(order: str, extrinsic: bool) -> None:
    rng = np.random.default_rng(12)
    angles = rng.uniform(-2 * np.pi, 2 * np.pi, (2000, 3))
    assert_same_rotation(
        from_euler(angles, order, extrinsic=extrinsic), scipy_from_euler(angles, order, extrinsic)
    )
    q = normalized(rng.normal(size=(2000, 4)))
    ours = as_euler(q, order, extrinsic=extrinsic)
    theirs = scipy_as_euler(q, order, extrinsic)
    far = lock_distance(theirs, order) > NEAR_LOCK
    assert far.sum() > 1900
    assert angle_diff(ours, theirs)[far].max() <= TOL


def test_bvh_zyx_is_rz_ry_rx() -> None:
    """BVH ``Zrotation Yrotation Xrotation`` with angles (a, b, c) is ``Rz(a) @ Ry(b) @ Rx(c)``."""

    def rx(t: float) -> np.ndarray:
        c, s = np.cos(t), np.sin(t)
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])

    def ry(t: float) -> np.ndarray:
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])

    def rz(t: float) -> np.ndarray:
        c, s = np.cos(t), np.sin(t)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])

    a, b, c = 0.3, -1.1, 2.5
    m = quat.as_matrix(from_euler([a, b, c], "zyx"))
    np.testing.assert_allclose(m, rz(a) @ ry(b) @ rx(c), rtol=0, atol=TOL)
    m = quat.as_matrix(from_euler([a, b, c], "zyx", extrinsic=True))
    np.testing.assert_allclose(m, rx(c) @ ry(b) @ rz(a), rtol=0, atol=TOL)
    m = quat.as_matrix(from_euler([a, b, c], "yxy"))
    np.testing.assert_allclose(m, ry(a) @ rx(b) @ ry(c), rtol=0, atol=TOL)


@given(order=orders, theta=st.floats(-10.0, 10.0))
def test_single_angle_is_axis_rotation(order: str, theta: float) -> None:
    for slot in range(3):
        angles = np.zeros(3)
        angles[slot] = theta
        axis = np.zeros(3)
        axis["xyz".index(order[slot])] = 1.0
        expected = np.append(np.sin(theta / 2) * axis, np.cos(theta / 2))
        for extrinsic in (False, True):
            assert_same_rotation(from_euler(angles, order, extrinsic=extrinsic), expected)


@many
@given(order=orders, angles=euler_angles())
def test_intrinsic_is_reversed_extrinsic(order: str, angles: np.ndarray) -> None:
    assert_same_rotation(
        from_euler(angles, order), from_euler(angles[..., ::-1], order[::-1], extrinsic=True)
    )


def test_order_is_case_insensitive() -> None:
    angles = np.array([0.4, -0.2, 1.3])
    for extrinsic in (False, True):
        ref = from_euler(angles, "zyx", extrinsic=extrinsic)
        for spelled in ("ZYX", "ZyX", "zYx"):
            np.testing.assert_array_equal(from_euler(angles, spelled, extrinsic=extrinsic), ref)
            np.testing.assert_array_equal(
                as_euler(ref, spelled, extrinsic=extrinsic),
                as_euler(ref, "zyx", extrinsic=extrinsic),
            )


# --- as_euler --------------------------------------------------------------------------------


@many
@given(order=orders, extrinsic=st.booleans(), q=unit_quats())
def test_as_euler_matches_scipy(order: str, extrinsic: bool, q: np.ndarray) -> None:
    ours = as_euler(q, order, extrinsic=extrinsic)
    assert ours.shape == (*q.shape[:-1], 3)
    assert_in_range(ours, order)
    theirs = scipy_as_euler(q, order, extrinsic)
    far = lock_distance(theirs, order) > NEAR_LOCK
    assert angle_diff(ours, theirs)[far].max(initial=0.0) <= TOL
    # near the lock the split between the outer angles is ill-conditioned, the middle is not
    assert angle_diff(ours[..., 1], theirs[..., 1]).max(initial=0.0) <= 1e-9


@many
@given(order=orders, extrinsic=st.booleans(), q=quats())
def test_round_trip_from_quat(order: str, extrinsic: bool, q: np.ndarray) -> None:
    """``from_euler(as_euler(q)) == q`` up to sign and norm, gimbal lock or not."""
    angles = as_euler(q, order, extrinsic=extrinsic)
    assert_in_range(angles, order)
    assert_same_rotation(from_euler(angles, order, extrinsic=extrinsic), normalized(q))


@many
@given(order=orders, extrinsic=st.booleans(), data=st.data())
def test_round_trip_from_angles(order: str, extrinsic: bool, data: st.DataObject) -> None:
    """Angles in the canonical ranges, away from gimbal lock, come back unchanged."""
    angles = data.draw(euler_angles(limit=np.pi))
    middle = np.abs(angles[..., 1]) / np.pi  # in [0, 1]
    span = np.pi - 2 * NEAR_LOCK
    angles[..., 1] = NEAR_LOCK + middle * span
    if order[0] != order[2]:
        angles[..., 1] -= np.pi / 2
    back = as_euler(from_euler(angles, order, extrinsic=extrinsic), order, extrinsic=extrinsic)
    assert angle_diff(back, angles).max(initial=0.0) <= TOL


@pytest.mark.parametrize(("order", "extrinsic"), CASES)
def test_gimbal_lock(order: str, extrinsic: bool) -> None:
    """Exactly at the lock: third angle zero (as scipy does), and the rotation is kept."""
    locks = [0.0, np.pi] if order[0] == order[2] else [np.pi / 2, -np.pi / 2]
    outer = [(0.3, 0.7), (-2.0, 3.0), (np.pi, np.pi), (0.0, 0.0), (1.1, -2.9), (-np.pi, 0.5)]
    angles = np.array([[a, m, c] for m in locks for a, c in outer])
    q = from_euler(angles, order, extrinsic=extrinsic)
    back = as_euler(q, order, extrinsic=extrinsic)
    assert_in_range(back, order)
    np.testing.assert_array_equal(back[:, 2], 0.0)
    assert_same_rotation(from_euler(back, order, extrinsic=extrinsic), q)
    assert angle_diff(back, scipy_as_euler(q, order, extrinsic)).max() <= TOL


@pytest.mark.parametrize(("order", "extrinsic"), CASES)
def test_near_gimbal_lock_round_trip(order: str, extrinsic: bool) -> None:
    rng = np.random.default_rng(7)
    offsets = 10.0 ** -np.arange(1, 17)
    locks = [0.0, np.pi] if order[0] == order[2] else [np.pi / 2, -np.pi / 2]
    middles = np.concatenate([lock + sign * offsets for lock in locks for sign in (-1, 1)])
    angles = rng.uniform(-np.pi, np.pi, (middles.size, 3))
    angles[:, 1] = middles
    q = from_euler(angles, order, extrinsic=extrinsic)
    back = as_euler(q, order, extrinsic=extrinsic)
    assert_in_range(back, order)
    assert_same_rotation(from_euler(back, order, extrinsic=extrinsic), q)


@many
@given(order=orders, extrinsic=st.booleans(), q=unit_quats(), scale=st.floats(1e-3, 1e3))
def test_as_euler_ignores_sign_and_norm(
    order: str, extrinsic: bool, q: np.ndarray, scale: float
) -> None:
    ref = as_euler(q, order, extrinsic=extrinsic)
    for other in (-q, scale * q):
        angles = as_euler(other, order, extrinsic=extrinsic)
        assert_same_rotation(from_euler(angles, order, extrinsic=extrinsic), q)
        far = lock_distance(ref, order) > NEAR_LOCK
        assert angle_diff(angles, ref)[far].max(initial=0.0) <= TOL


def test_identity() -> None:
    for order in ORDERS:
        for extrinsic in (False, True):
            np.testing.assert_array_equal(
                from_euler(np.zeros(3), order, extrinsic=extrinsic), [0.0, 0.0, 0.0, 1.0]
            )
            angles = as_euler([0.0, 0.0, 0.0, 1.0], order, extrinsic=extrinsic)
            assert_same_rotation(from_euler(angles, order, extrinsic=extrinsic), quat.identity())


def test_broadcast_shapes() -> None:
    rng = np.random.default_rng(3)
    angles = rng.uniform(-3, 3, (2, 3, 3))
    q = from_euler(angles, "zxy")
    assert q.shape == (2, 3, 4)
    np.testing.assert_array_equal(q[1, 2], from_euler(angles[1, 2], "zxy"))
    assert from_euler(angles[0, 0], "zxy").shape == (4,)
    back = as_euler(q, "zxy")
    assert back.shape == (2, 3, 3)
    np.testing.assert_array_equal(back[1, 2], as_euler(q[1, 2], "zxy"))
    assert as_euler(q[0, 0], "zxy").shape == (3,)
    assert from_euler(np.zeros((0, 3)), "xyz").shape == (0, 4)
    assert as_euler(np.zeros((0, 4)), "xyz").shape == (0, 3)


# --- bad input -------------------------------------------------------------------------------

BAD_ORDERS = ["xxy", "xyy", "zzz", "xy", "xyzx", "", "abc", "x y", "xyw", None, 3, ("x", "y", "z")]


@pytest.mark.parametrize("order", BAD_ORDERS)
def test_bad_order(order: object) -> None:
    with pytest.raises(ValidationError) as info:
        from_euler([0.0, 0.0, 0.0], order)  # type: ignore[arg-type]
    message = str(info.value)
    assert message.startswith("order: expected 3 letters of x, y, z")
    assert repr(order) in message
    with pytest.raises(ValidationError, match=r"^order: expected"):
        as_euler([0.0, 0.0, 0.0, 1.0], order, extrinsic=True)  # type: ignore[arg-type]


def test_bad_order_message() -> None:
    with pytest.raises(ValidationError) as info:
        from_euler([0.0, 0.0, 0.0], "xxy")
    assert str(info.value) == (
        "order: expected 3 letters of x, y, z with no two neighbours equal, got 'xxy'"
    )


@pytest.mark.parametrize("shape", [(), (4,), (2,), (5, 2), (3, 3, 1)])
def test_bad_angles_shape(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValidationError, match=r"^angles: expected shape \(\.\.\., 3\)"):
        from_euler(np.zeros(shape), "xyz")


@pytest.mark.parametrize("shape", [(), (3,), (5,), (2, 3), (4, 1)])
def test_bad_quat_shape(shape: tuple[int, ...]) -> None:
    with pytest.raises(ValidationError, match=r"^quat: expected shape \(\.\.\., 4\)"):
        as_euler(np.ones(shape), "xyz")


def test_non_numeric_angles() -> None:
    with pytest.raises(ValidationError, match=r"^angles: expected an array of numbers"):
        from_euler(["a", "b", "c"], "xyz")


def test_zero_quaternion() -> None:
    q = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]])
    for order in ("xyz", "zyz"):
        with pytest.raises(ValidationError, match="zero quaternion"):
            as_euler(q, order)


def test_extrinsic_is_keyword_only() -> None:
    with pytest.raises(TypeError):
        from_euler([0.0, 0.0, 0.0], "xyz", True)  # type: ignore[call-arg]
    with pytest.raises(TypeError):
        as_euler([0.0, 0.0, 0.0, 1.0], "xyz", True)  # type: ignore[call-arg]
