"""Hermite / Catmull-Rom / cardinal / Kochanek-Bartels tracks, the C1 rotation spline and
extrapolation, against closed forms and scipy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicHermiteSpline
from scipy.spatial.transform import Rotation, Slerp

from armatura.anim import Channel, Clip, Track, evaluate, sample
from armatura.anim.curves import tangents
from armatura.errors import ValidationError
from armatura.skeleton import Skeleton

T = np.array([0.0, 0.4, 1.5, 2.0, 3.2])
V = np.array([[0.0, 1.0], [1.0, -1.0], [0.5, 2.0], [2.0, 0.0], [1.0, 1.0]])


def test_catmull_rom_tangents_closed_form() -> None:
    tin, tout = tangents.kochanek_bartels_tangents(T, V)
    want = (V[2:] - V[:-2]) / (T[2:] - T[:-2])[:, None]
    np.testing.assert_allclose(tout[1:-1], want, atol=1e-15)
    np.testing.assert_allclose(tin, tout)
    np.testing.assert_allclose(tout[0], (V[1] - V[0]) / (T[1] - T[0]))
    np.testing.assert_allclose(tout[-1], (V[-1] - V[-2]) / (T[-1] - T[-2]))


def test_catmull_rom_matches_scipy_hermite() -> None:
    track = tangents.catmull_rom(T, V)
    tin, _ = tangents.kochanek_bartels_tangents(T, V)
    t = np.linspace(0, 3.2, 301)
    np.testing.assert_allclose(evaluate(track, t), CubicHermiteSpline(T, V, tin)(t), atol=1e-12)


def test_kochanek_bartels_hand_computed_key() -> None:
    # key 1 of T/V with T=0.3, C=-0.5, B=0.2
    a, b = V[1] - V[0], V[2] - V[1]
    tt, c, bb = 0.3, -0.5, 0.2
    scale = 2.0 / (T[2] - T[0])
    out = ((1 - tt) * (1 + c) * (1 + bb) / 2 * a + (1 - tt) * (1 - c) * (1 - bb) / 2 * b) * scale
    inn = ((1 - tt) * (1 - c) * (1 + bb) / 2 * a + (1 - tt) * (1 + c) * (1 - bb) / 2 * b) * scale
    tin, tout = tangents.kochanek_bartels_tangents(T, V, tension=tt, continuity=c, bias=bb)
    np.testing.assert_allclose(tout[1], out, atol=1e-15)
    np.testing.assert_allclose(tin[1], inn, atol=1e-15)


def test_cardinal_full_tension_is_flat() -> None:
    tin, tout = tangents.kochanek_bartels_tangents(T, V, tension=1.0)
    np.testing.assert_array_equal(tin, 0.0)
    np.testing.assert_array_equal(tout, 0.0)


def derivative(track: Track, t: np.ndarray, h: float = 1e-6, rotation: bool = False):
    return (
        evaluate(track, t + h, rotation=rotation) - evaluate(track, t - h, rotation=rotation)
    ) / (2 * h)


@settings(max_examples=30, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    tension=st.floats(-0.5, 0.9),
    bias=st.floats(-0.9, 0.9),
)
def test_c1_modes_pass_keys_and_have_continuous_derivative(
    seed: int, tension: float, bias: float
) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.2, 1.5, 6))
    values = rng.normal(size=(6, 3))
    for track in (
        tangents.catmull_rom(times, values),
        tangents.cardinal(times, values, tension=tension),
        tangents.kochanek_bartels(times, values, tension=tension, bias=bias),
    ):
        np.testing.assert_allclose(evaluate(track, times), values, atol=1e-12)
        inner = times[1:-1]
        left = (evaluate(track, inner) - evaluate(track, inner - 1e-7)) / 1e-7
        right = (evaluate(track, inner + 1e-7) - evaluate(track, inner)) / 1e-7
        np.testing.assert_allclose(left, right, atol=2e-5 * (1 + np.abs(left).max()))


def test_hermite_shape_mismatch() -> None:
    with pytest.raises(ValidationError, match="in_tangents: expected shape"):
        tangents.hermite(T, V, np.zeros((5, 3)))
    with pytest.raises(ValidationError, match="tension: expected a number or one per key"):
        tangents.kochanek_bartels(T, V, tension=[0.1, 0.2])


def random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    # a smooth-ish sequence: random walk of small rotations
    steps = Rotation.from_rotvec(rng.normal(scale=0.6, size=(n, 3)))
    q = [Rotation.identity()]
    for s in steps[1:]:
        q.append(q[-1] * s)
    out = Rotation.concatenate(q).as_quat()
    return out * np.where(rng.random(n) < 0.3, -1.0, 1.0)[:, None]  # random signs


def test_rotation_spline_two_keys_is_slerp() -> None:
    keys = Rotation.from_euler("xyz", [[0, 0, 0], [40, 70, -20]], degrees=True)
    track = Track(np.array([0.5, 2.0]), keys.as_quat(), "rotation_spline")
    t = np.linspace(0.5, 2.0, 31)
    got = evaluate(track, t, rotation=True)
    want = Slerp([0.5, 2.0], keys)(t).as_quat()
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, want)), 1.0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_rotation_spline_unit_through_keys_and_c1(seed: int) -> None:
    rng = np.random.default_rng(seed)
    times = np.cumsum(rng.uniform(0.1, 1.0, 7))
    q = random_quats(rng, 7)
    track = Track(times, q, "rotation_spline")
    got = evaluate(track, times, rotation=True)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, q)), 1.0, atol=1e-10)
    dense = evaluate(track, np.linspace(times[0], times[-1], 500), rotation=True)
    np.testing.assert_allclose(np.linalg.norm(dense, axis=-1), 1.0, atol=1e-12)
    # body-frame angular velocity just before and after each inner key (scipy)
    h = 1e-6
    inner = times[1:-1]
    at = Rotation.from_quat(evaluate(track, inner, rotation=True))
    before = Rotation.from_quat(evaluate(track, inner - h, rotation=True))
    after = Rotation.from_quat(evaluate(track, inner + h, rotation=True))
    w_left = (before.inv() * at).as_rotvec() / h
    w_right = (at.inv() * after).as_rotvec() / h
    np.testing.assert_allclose(w_left, w_right, atol=1e-3 * (1 + np.abs(w_left).max()))


def test_rotation_spline_only_for_rotations() -> None:
    q = Rotation.random(2, random_state=1).as_quat()
    track = Track(np.array([0.0, 1.0]), q, "rotation_spline")
    with pytest.raises(ValidationError, match="rotation_spline is for rotation channels"):
        Channel("j", "weights", track)
    with pytest.raises(ValidationError, match="only rotation channels"):
        evaluate(track, [0.5])
    with pytest.raises(ValidationError, match="rotation_spline keys are quaternions"):
        Track(np.array([0.0, 1.0]), np.zeros((2, 3)), "rotation_spline")


LINEAR = Track(np.array([1.0, 2.0, 4.0]), np.array([[0.0], [2.0], [3.0]]))


def test_extrapolation_clamp_and_linear() -> None:
    t = np.array([0.0, 1.0, 5.0])
    np.testing.assert_allclose(evaluate(LINEAR, t)[:, 0], [0, 0, 3])
    np.testing.assert_allclose(evaluate(LINEAR, t, extrapolation="linear")[:, 0], [-2, 0, 3.5])
    step = Track(LINEAR.times, LINEAR.values, "step")
    np.testing.assert_allclose(evaluate(step, t, extrapolation="linear")[:, 0], [0, 0, 3])
    cubic = tangents.hermite([0.0, 1.0], [[0.0], [1.0]], [[2.0], [-3.0]])
    np.testing.assert_allclose(
        evaluate(cubic, [-1.0, 3.0], extrapolation="linear")[:, 0], [-2.0, 1.0 - 6.0]
    )


def test_extrapolation_cycles() -> None:
    # period 3 s from 1 to 4
    t = np.array([4.0, 4.5, 7.0, 8.5, -0.5])
    np.testing.assert_allclose(
        evaluate(LINEAR, t, extrapolation="loop")[:, 0], [3, 1, 3, 2.25, 2.25]
    )
    np.testing.assert_allclose(
        evaluate(LINEAR, t, extrapolation="pingpong")[:, 0], [3, 2.75, 0, 2.25, 2.25]
    )
    # cycle with offset: each loop starts 3 higher
    np.testing.assert_allclose(
        evaluate(LINEAR, t, extrapolation="cycle_offset")[:, 0], [3, 4, 6, 8.25, -0.75]
    )


def test_cycle_offset_rotation_accumulates_turns() -> None:
    q = Rotation.from_euler("y", [[0], [30], [90]], degrees=True).as_quat()
    track = Track(np.array([0.0, 1.0, 2.0]), q)
    got = evaluate(track, [2.0, 3.0, 4.0, 6.5], rotation=True, extrapolation="cycle_offset")
    want = Rotation.from_euler("y", [[90], [120], [180], [285]], degrees=True).as_quat()
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, want)), 1.0, atol=1e-12)


def test_linear_extrapolation_rotation_keeps_spinning() -> None:
    q = Rotation.from_euler("z", [[0], [10]], degrees=True).as_quat()
    track = Track(np.array([0.0, 1.0]), q)
    got = evaluate(track, [3.0, -2.0], rotation=True, extrapolation="linear")
    want = Rotation.from_euler("z", [[30], [-20]], degrees=True).as_quat()
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", got, want)), 1.0, atol=1e-12)


def test_sample_clip_cycle_offset_walk_advances() -> None:
    skel = Skeleton.from_offsets(["root"], [-1], np.zeros((1, 3)))
    walk = Track(np.array([0.0, 1.0]), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 1.5]]))
    clip = Clip("walk", (Channel("root", "translation", walk),))
    pose = sample(clip, skel, [0.5, 1.5, 2.5], extrapolation="cycle_offset")
    np.testing.assert_allclose(pose.translation[:, 0, 2], [0.75, 2.25, 3.75])


def test_extrapolation_unknown() -> None:
    with pytest.raises(ValidationError, match="extrapolation: expected one of"):
        evaluate(LINEAR, [0.0], extrapolation="mirror")  # type: ignore[arg-type]
