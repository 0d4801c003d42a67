"""Spline paths against independent references: closed forms, hand-written basis matrices,
de Casteljau and Barry-Goldman written here, scipy quadrature, and hypothesis laws."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy.integrate import quad, quad_vec

from armatura.anim import evaluate
from armatura.anim.paths import (
    ArcLengthTable,
    SplinePath,
    arc_length_table,
    at_distance,
    distance,
    length,
    look_at_frames,
    orientation,
    parameter_at_distance,
    path_clip,
    position,
    profile_distance,
    sample_motion,
    second_derivative,
    tangent,
    transport_frames,
)
from armatura.errors import ValidationError
from armatura.math import quat
from strategies import unit_quats

RNG = np.random.default_rng(7)
UP = np.array([0.0, 1.0, 0.0])


# --- reference implementations and fixtures -------------------------------------------------


def barry_goldman(p: np.ndarray, alpha: float, s: np.ndarray) -> np.ndarray:
    """The Catmull-Rom segment between p[1] and p[2] by the Barry-Goldman pyramid."""
    t = [0.0]
    for i in range(3):
        t.append(t[-1] + np.linalg.norm(p[i + 1] - p[i]) ** alpha)
    x = (t[1] + s * (t[2] - t[1]))[:, None]

    def lerp(a: np.ndarray, b: np.ndarray, ta: float, tb: float) -> np.ndarray:
        return ((tb - x) * a + (x - ta) * b) / (tb - ta)

    a1 = lerp(p[0], p[1], t[0], t[1])
    a2 = lerp(p[1], p[2], t[1], t[2])
    a3 = lerp(p[2], p[3], t[2], t[3])
    b1 = lerp(a1, a2, t[0], t[2])
    b2 = lerp(a2, a3, t[1], t[3])
    return lerp(b1, b2, t[1], t[2])


def de_casteljau(p: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Bezier curve of any degree at parameters t by repeated linear interpolation."""
    pts = np.broadcast_to(p, (t.size, *p.shape)).copy()
    tt = t[:, None, None]
    while pts.shape[1] > 1:
        pts = (1.0 - tt) * pts[:, :-1] + tt * pts[:, 1:]
    return pts[:, 0]


def helix_points(turns: float, per_turn: int, r: float = 1.5, h: float = 2.0) -> np.ndarray:
    th = np.linspace(0.0, 2 * np.pi * turns, int(turns * per_turn) + 1)
    return np.stack([r * np.cos(th), h * th / (2 * np.pi), r * np.sin(th)], axis=-1)


S_CURVE = np.array(
    [[0, 0, 0], [4, 0, 0], [4, 0, 0.6], [0, 0.3, 0.6], [0, 0.3, 1.2], [4, 0.6, 1.2], [4, 1, 3]],
    dtype=float,
)
UNEVEN = np.cumsum(
    np.concatenate(
        [
            np.zeros((1, 3)),
            RNG.normal(size=(9, 3))
            * np.array([0.01, 5, 0.02, 3, 0.001, 8, 0.5, 0.05, 10])[:, None],
        ]
    ),
    axis=0,
)


def loop_the_loop(drift: float = 0.0) -> np.ndarray:
    """Level run-in along +Z, a vertical loop of radius 5 m over the top, level run-out."""
    th = np.linspace(0.0, 2 * np.pi, 40)
    loop = np.stack([drift * th / (2 * np.pi), 5 * (1 - np.cos(th)), 5 * np.sin(th) + 2 * th], -1)
    before = np.array([[0.0, 0.0, -10.0], [0.0, 0.0, -5.0]])
    after = loop[-1] + np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 10.0]])
    return np.concatenate([before, loop, after])


def quad_length(path: SplinePath, a: float = 0.0, b: float | None = None) -> float:
    """Arc length by scipy's adaptive quadrature, segment by segment."""
    b = float(path.segments) if b is None else b
    edges = np.unique(np.clip(np.concatenate([[a, b], np.arange(path.segments + 1)]), a, b))
    return sum(
        quad(lambda u: float(np.linalg.norm(tangent(path, u))), lo, hi, epsabs=1e-13, limit=200)[0]
        for lo, hi in itertools.pairwise(edges)
    )


def axes(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    m = quat.as_matrix(q)
    return m[..., 0], m[..., 1], m[..., 2]


def unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, accurate for tiny angles (atan2 of |cross| and dot)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


def assert_orthonormal(q: np.ndarray) -> None:
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)
    m = quat.as_matrix(q)
    np.testing.assert_allclose(
        np.swapaxes(m, -1, -2) @ m, np.broadcast_to(np.eye(3), m.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(m), 1.0, atol=1e-12)


# --- curves ---------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_catmull_rom_matches_barry_goldman_pyramid(alpha: float) -> None:
    pts = RNG.normal(size=(6, 3)) * np.array([1.0, 3.0, 0.2])
    path = SplinePath("catmull_rom", pts, alpha=alpha)
    s = np.linspace(0.0, 1.0, 21)
    for i in range(1, 4):  # inner segments have four real neighbours
        want = barry_goldman(pts[i - 1 : i + 3], alpha, s)
        np.testing.assert_allclose(position(path, i + s), want, atol=1e-12)


def test_catmull_rom_ends_use_reflected_phantom_points() -> None:
    pts = RNG.normal(size=(4, 3))
    path = SplinePath("catmull_rom", pts)
    s = np.linspace(0.0, 1.0, 11)
    first = np.stack([2 * pts[0] - pts[1], pts[0], pts[1], pts[2]])
    np.testing.assert_allclose(position(path, s), barry_goldman(first, 0.5, s), atol=1e-12)


def test_centripetal_catmull_rom_through_circle_points_follows_the_circle() -> None:
    r = 3.0
    errors = []
    for n in (8, 16, 32):
        th = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        pts = np.stack([r * np.cos(th), np.full(n, 0.5), r * np.sin(th)], axis=-1)
        path = SplinePath("catmull_rom", pts, closed=True)
        x = position(path, np.linspace(0.0, n, 4001))
        radial = np.abs(np.hypot(x[:, 0], x[:, 2]) / r - 1.0)
        np.testing.assert_allclose(x[:, 1], 0.5, atol=1e-14)
        assert radial.max() < (2 * np.pi / n) ** 4 / 20  # interpolation error O(h^4)
        errors.append(radial.max())
    assert errors[1] / errors[2] > 12  # fourth order: about 16x per halving


def test_bspline_matches_hand_evaluated_basis() -> None:
    pts = RNG.normal(size=(7, 3))
    path = SplinePath("bspline", pts)
    t = np.linspace(0.0, 1.0, 13)[:, None]
    basis = [
        (1 - t) ** 3 / 6,
        (3 * t**3 - 6 * t**2 + 4) / 6,
        (-3 * t**3 + 3 * t**2 + 3 * t + 1) / 6,
        t**3 / 6,
    ]
    first = [-((1 - t) ** 2) / 2, (3 * t**2 - 4 * t) / 2, (-3 * t**2 + 2 * t + 1) / 2, t**2 / 2]
    second = [1 - t, 3 * t - 2, -3 * t + 1, t]
    for i in range(path.segments):
        p = pts[i : i + 4]
        u = i + t[:, 0]
        np.testing.assert_allclose(
            position(path, u), sum(b * p[k] for k, b in enumerate(basis)), atol=1e-13
        )
        np.testing.assert_allclose(
            tangent(path, u), sum(b * p[k] for k, b in enumerate(first)), atol=1e-13
        )
        np.testing.assert_allclose(
            second_derivative(path, u), sum(b * p[k] for k, b in enumerate(second)), atol=1e-12
        )


def test_bspline_clamped_starts_and_ends_at_the_end_points() -> None:
    pts = RNG.normal(size=(5, 3))
    path = SplinePath("bspline", pts, clamped=True)
    assert path.segments == 4
    np.testing.assert_allclose(position(path, [0.0, 4.0]), pts[[0, -1]], atol=1e-14)
    np.testing.assert_allclose(tangent(path, 0.0), pts[1] - pts[0], atol=1e-14)
    np.testing.assert_allclose(second_derivative(path, 0.0), 0.0, atol=1e-13)


def test_closed_bspline_is_c2_across_the_seam() -> None:
    pts = RNG.normal(size=(5, 3))
    path = SplinePath("bspline", pts, closed=True)
    eps = 1e-9
    for f in (position, tangent, second_derivative):
        np.testing.assert_allclose(f(path, 5.0 - eps), f(path, eps), atol=1e-7)
    np.testing.assert_allclose(position(path, 7.25), position(path, 2.25), atol=1e-14)


def test_bezier_chain_matches_de_casteljau() -> None:
    pts = RNG.normal(size=(10, 3))
    path = SplinePath("bezier", pts)
    assert path.segments == 3
    t = np.linspace(0.0, 1.0, 17)
    for i in range(3):
        p = pts[3 * i : 3 * i + 4]
        np.testing.assert_allclose(position(path, i + t), de_casteljau(p, t), atol=1e-13)
        # the hodograph of a cubic is the quadratic on 3 (p[k + 1] - p[k]); at a join (t = 1)
        # derivatives are those of the next segment, except at the very end
        tt = t if i == 2 else t[:-1]
        hodo = 3 * np.diff(p, axis=0)
        np.testing.assert_allclose(tangent(path, i + tt), de_casteljau(hodo, tt), atol=1e-12)
        hodo2 = 6 * np.diff(p, n=2, axis=0)
        np.testing.assert_allclose(
            second_derivative(path, i + tt), de_casteljau(hodo2, tt), atol=1e-12
        )


@pytest.mark.parametrize("kind", ["catmull_rom", "bspline"])
def test_derivatives_match_finite_differences(kind: str) -> None:
    path = SplinePath(kind, UNEVEN[:8] if kind == "bspline" else S_CURVE)
    u = np.linspace(0.05, path.segments - 0.05, 57) + 0.013  # away from segment joins
    u = u[np.abs(u - np.round(u)) > 2e-3]
    h = 1e-5
    fd1 = (position(path, u + h) - position(path, u - h)) / (2 * h)
    fd2 = (tangent(path, u + h) - tangent(path, u - h)) / (2 * h)
    np.testing.assert_allclose(tangent(path, u), fd1, rtol=1e-7, atol=1e-7)
    np.testing.assert_allclose(second_derivative(path, u), fd2, rtol=1e-6, atol=1e-6)


def test_moving_control_points_evaluate_in_one_call() -> None:
    frames = 6
    pts = S_CURVE[None] + RNG.normal(size=(frames, 1, 3)) + np.linspace(0, 1, 7)[None, :, None]
    path = SplinePath("catmull_rom", pts)
    u = np.linspace(0.0, path.segments, frames)
    got = position(path, u)  # one u per frame's path
    assert got.shape == (frames, 3)
    for k in range(frames):
        np.testing.assert_allclose(
            got[k], position(SplinePath("catmull_rom", pts[k]), u[k]), atol=1e-14
        )
    every = SplinePath("catmull_rom", pts[:, None])  # batch (T, 1): every path at every u
    grid = np.linspace(0.0, 6.0, 11)
    assert position(every, grid).shape == (frames, 11, 3)
    np.testing.assert_allclose(
        position(every, grid)[2], position(SplinePath("catmull_rom", pts[2]), grid), atol=1e-14
    )
    assert length(path).shape == (frames,)


def test_parameters_clamp_on_open_and_wrap_on_closed_paths() -> None:
    open_path = SplinePath("catmull_rom", S_CURVE)
    np.testing.assert_allclose(position(open_path, [-3.0, 99.0]), S_CURVE[[0, -1]], atol=1e-14)
    closed = SplinePath("catmull_rom", S_CURVE, closed=True)
    assert closed.segments == 7
    np.testing.assert_allclose(position(closed, 7.0), S_CURVE[0], atol=1e-14)
    np.testing.assert_allclose(
        position(closed, [-0.5, 9.25]), position(closed, [6.5, 2.25]), atol=1e-13
    )


points_strategy = st.integers(2, 7).flatmap(
    lambda k: hnp.arrays(np.float64, (k, 3), elements=st.floats(-10, 10, allow_subnormal=False))
)


def extent(pts: np.ndarray) -> float:
    return float(np.max(np.abs(pts - pts[0])))


@settings(max_examples=60, deadline=None)
@given(points_strategy, st.sampled_from([0.0, 0.5, 1.0]), st.booleans())
def test_catmull_rom_interpolates_its_control_points(pts, alpha, closed) -> None:
    assume(extent(pts) > 1e-3 and (not closed or len(pts) >= 3))
    path = SplinePath("catmull_rom", pts, alpha=alpha, closed=closed)
    got = position(path, np.arange(len(pts)))
    assert np.all(np.isfinite(position(path, np.linspace(0, path.segments, 50))))
    np.testing.assert_allclose(got, pts, atol=1e-12 * (1 + np.abs(pts).max()))


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 3).flatmap(
        lambda n: hnp.arrays(np.float64, (3 * n + 1, 3), elements=st.floats(-10, 10))
    )
)
def test_bezier_chain_passes_through_segment_ends(pts) -> None:
    assume(extent(pts) > 1e-3)
    path = SplinePath("bezier", pts)
    np.testing.assert_allclose(position(path, np.arange(path.segments + 1)), pts[::3], atol=1e-12)


# --- arc length -----------------------------------------------------------------------------


def test_helix_length_matches_closed_form() -> None:
    r, h, turns = 1.5, 2.0, 2
    want = turns * np.sqrt((2 * np.pi * r) ** 2 + h**2)
    errors = []
    for per_turn in (32, 64):
        got = float(length(SplinePath("catmull_rom", helix_points(turns, per_turn, r, h))))
        errors.append(abs(got / want - 1))
    assert errors[1] < 1e-5  # the spline is within 1e-5 of the helix it samples
    assert errors[0] / errors[1] > 8  # and converges to it


@pytest.mark.parametrize(
    ("kind", "points", "options"),
    [
        ("catmull_rom", UNEVEN, {"alpha": 0.5}),
        ("catmull_rom", UNEVEN, {"alpha": 0.0}),
        ("catmull_rom", S_CURVE, {"alpha": 1.0, "closed": True}),
        ("bspline", UNEVEN, {}),
        ("bspline", S_CURVE, {"clamped": True}),
        ("bezier", UNEVEN, {}),
    ],
)
def test_length_matches_scipy_quad(kind: str, points: np.ndarray, options: dict) -> None:
    path = SplinePath(kind, points, **options)
    np.testing.assert_allclose(length(path), quad_length(path), rtol=1e-11)


def test_at_distance_inverts_arc_length_against_scipy_quad() -> None:
    path = SplinePath("catmull_rom", UNEVEN)
    total = float(length(path))
    s = np.array([0.0, 1e-3, 0.37, 2.5, 0.5 * total, total - 1e-4, total])
    u = parameter_at_distance(path, s)
    got = [quad_length(path, 0.0, float(x)) for x in u]
    np.testing.assert_allclose(got, s, atol=1e-10 * total)
    np.testing.assert_allclose(distance(path, u), s, atol=1e-10 * total)
    np.testing.assert_allclose(at_distance(path, s), position(path, u), atol=1e-14)


def test_arc_length_table_can_be_reused() -> None:
    path = SplinePath("bspline", UNEVEN, closed=True)
    table = arc_length_table(path)
    assert isinstance(table, ArcLengthTable)
    assert table.parameters[0] == 0 and table.parameters[-1] == path.segments
    np.testing.assert_allclose(length(table), length(path), rtol=1e-15)
    total = float(table.total)
    # closed paths wrap distances
    np.testing.assert_allclose(at_distance(table, 1.5 + total), at_distance(table, 1.5), atol=1e-12)


@settings(max_examples=40, deadline=None)
@given(points_strategy, st.sampled_from(["catmull_rom", "bspline"]))
def test_arc_length_increases_monotonically(pts, kind) -> None:
    assume(extent(pts) > 1e-3)
    path = SplinePath(kind, pts, clamped=kind == "bspline")
    s = distance(path, np.linspace(0.0, path.segments, 301))
    total = float(length(path))
    assert s[0] == 0.0
    assert np.all(np.diff(s) >= -1e-12 * total)
    np.testing.assert_allclose(s[-1], total, rtol=1e-12)


@settings(max_examples=40, deadline=None)
@given(points_strategy, st.sampled_from(["catmull_rom", "bspline", "bezier"]))
def test_at_distance_of_length_is_the_end_point(pts, kind) -> None:
    if kind == "bezier":
        pts = np.concatenate([pts, pts[::-1] + 1.0])[:4]
    assume(extent(pts) > 1e-3)
    path = SplinePath(kind, pts, clamped=kind == "bspline")
    total = length(path)
    np.testing.assert_allclose(at_distance(path, total), pts[-1], atol=1e-12 * (1 + extent(pts)))
    np.testing.assert_allclose(at_distance(path, 0.0), pts[0], atol=1e-12 * (1 + extent(pts)))
    s = np.sort(np.linspace(0.0, 1.0, 41) * total)
    assert np.all(np.diff(parameter_at_distance(path, s)) >= -1e-12)


# --- timed motion ---------------------------------------------------------------------------

CONSTANT_SPEED_PATHS = {
    "helix": SplinePath("catmull_rom", helix_points(3, 12, r=2.0, h=0.9)),
    "s_curve_sharp_turns": SplinePath("catmull_rom", S_CURVE),
    "uneven_centripetal": SplinePath("catmull_rom", UNEVEN),
    "uneven_uniform": SplinePath("catmull_rom", UNEVEN, alpha=0.0),
    "uneven_bspline": SplinePath("bspline", UNEVEN),
}


@pytest.mark.parametrize("name", sorted(CONSTANT_SPEED_PATHS))
def test_constant_speed_is_exact_by_quadrature(name: str) -> None:
    path = CONSTANT_SPEED_PATHS[name]
    speed = 2.5
    times = np.linspace(0.0, float(length(path)) / speed, 801)
    motion = sample_motion(path, times, speed=speed)
    u = motion.parameter
    du = np.diff(u)
    # the arc length between consecutive samples, by scipy's adaptive vector quadrature
    arcs = quad_vec(
        lambda x: np.linalg.norm(tangent(path, u[:-1] + x * du), axis=-1) * du,
        0.0,
        1.0,
        epsabs=1e-13,
        epsrel=1e-12,
    )[0]
    measured = arcs / np.diff(times)
    assert np.max(np.abs(measured / speed - 1.0)) < 1e-6  # required: 1e-3; measured: ~1e-9
    np.testing.assert_allclose(np.linalg.norm(motion.velocity, axis=-1), speed, rtol=1e-12)


@pytest.mark.parametrize("name", ["helix", "s_curve_sharp_turns"])
def test_constant_speed_by_finite_differences(name: str) -> None:
    # a chord misses the arc by (curvature * step)^2 / 6: fine here; the uneven paths turn on
    # radii of 1e-4 m, which only the quadrature test above resolves
    path = CONSTANT_SPEED_PATHS[name]
    speed = 1.0
    dt = 5e-4
    times = np.arange(0.0, float(length(path)) / speed, dt)
    p = sample_motion(path, times, speed=speed).position
    measured = np.linalg.norm(p[2:] - p[:-2], axis=-1) / (2 * dt)
    assert np.max(np.abs(measured / speed - 1.0)) < 1e-3


def test_duration_and_profiles_reach_the_end_on_time() -> None:
    path = SplinePath("catmull_rom", S_CURVE)
    total = float(length(path))
    times = np.linspace(0.0, 4.0, 401)
    for profile in ("linear", "ease_in_out", "ease_in", "ease_out"):
        m = sample_motion(path, times, duration=4.0, profile=profile)
        assert np.all(np.diff(m.distance) >= 0)
        np.testing.assert_allclose(m.distance[[0, -1]], [0.0, total], atol=1e-12)
        np.testing.assert_allclose(m.position[-1], S_CURVE[-1], atol=1e-12)
    smooth = sample_motion(path, times, duration=4.0, profile="ease_in_out")
    speed = np.linalg.norm(smooth.velocity, axis=-1)
    np.testing.assert_allclose(speed[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(speed[200], 1.5 * total / 4.0, rtol=1e-12)  # peak of smoothstep
    np.testing.assert_allclose(smooth.distance[200], total / 2, rtol=1e-12)


def test_velocity_matches_finite_differences_of_positions() -> None:
    path = SplinePath("bspline", UNEVEN)
    times = np.linspace(0.5, 2.5, 9)
    h = 1e-6
    m = sample_motion(path, times, duration=3.0, profile="ease_in_out")
    fd = (
        sample_motion(path, times + h, duration=3.0, profile="ease_in_out").position
        - sample_motion(path, times - h, duration=3.0, profile="ease_in_out").position
    ) / (2 * h)
    np.testing.assert_allclose(m.velocity, fd, rtol=1e-5, atol=1e-6)


def test_callable_profile_maps_normalized_time_to_distance() -> None:
    path = SplinePath("catmull_rom", S_CURVE)
    total = float(length(path))
    m = sample_motion(path, [0.0, 1.0, 2.0], duration=2.0, profile=np.sqrt)
    np.testing.assert_allclose(m.distance, [0.0, np.sqrt(0.5) * total, total], rtol=1e-12)
    sigma, rate = profile_distance(lambda t: t**3, np.array([0.5]))
    np.testing.assert_allclose([sigma[0], rate[0]], [0.125, 0.75], rtol=1e-8)


def test_times_outside_the_motion_clamp_loop_or_pingpong() -> None:
    path = SplinePath("bspline", UNEVEN[:6], closed=True)
    d = 3.0
    clamp = sample_motion(path, [-1.0, 5.0], duration=d)
    np.testing.assert_allclose(clamp.position, position(path, [0.0, path.segments]), atol=1e-12)
    np.testing.assert_allclose(clamp.velocity, 0.0)
    loop = sample_motion(path, [0.7, 0.7 + d, 0.7 + 3 * d], duration=d, extrapolation="loop")
    np.testing.assert_allclose(loop.position[1:], loop.position[[0, 0]], atol=1e-12)
    ping = sample_motion(path, [0.7, 2 * d - 0.7], duration=d, extrapolation="pingpong")
    np.testing.assert_allclose(ping.position[1], ping.position[0], atol=1e-12)
    np.testing.assert_allclose(ping.velocity[1], -ping.velocity[0], atol=1e-12)


def test_moving_path_motion_uses_each_frames_path() -> None:
    frames = 5
    pts = S_CURVE[None] * np.linspace(1.0, 2.0, frames)[:, None, None]
    path = SplinePath("catmull_rom", pts)
    times = np.linspace(0.0, 1.0, frames)
    m = sample_motion(path, times, duration=1.0)
    for k in range(frames):
        one = sample_motion(SplinePath("catmull_rom", pts[k]), times[k], duration=1.0)
        np.testing.assert_allclose(m.position[k], one.position, atol=1e-12)


# --- orientation ----------------------------------------------------------------------------


@pytest.mark.parametrize("forward", ["+z", "-z"])
def test_parallel_frames_are_orthonormal_and_face_the_tangent(forward: str) -> None:
    path = SplinePath("catmull_rom", helix_points(2, 10))
    u = np.linspace(0.0, path.segments, 500)
    q = orientation(path, u, forward=forward)
    assert_orthonormal(q)
    _, _, z = axes(q)
    sign = 1.0 if forward == "+z" else -1.0
    np.testing.assert_allclose(sign * z, unit(tangent(path, u)), atol=1e-12)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)  # sign-continuous for slerp


@settings(max_examples=40, deadline=None)
@given(
    st.integers(2, 6).flatmap(
        lambda k: hnp.arrays(np.float64, (k, 3), elements=st.floats(-4, 4, allow_subnormal=False))
    ),
    unit_quats(()),
    st.sampled_from(["parallel", "look_ahead"]),
)
def test_frames_are_orthonormal_and_continuous_on_random_paths(wobble, turn_to, method) -> None:
    # steps heading roughly along +Z (never reversing, never coincident), then turned anywhere
    steps = quat.rotate(turn_to, wobble + np.array([0.0, 0.0, 5.0]))
    pts = np.concatenate([np.zeros((1, 3)), np.cumsum(steps, axis=0)])
    path = SplinePath("catmull_rom", pts)
    u = np.linspace(0.0, path.segments, 400)
    q = orientation(path, u, method=method)
    assert_orthonormal(q)
    assert np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)
    if method == "parallel":
        heading = unit(tangent(path, u))
        _, _, z = axes(q)
        np.testing.assert_allclose(z, heading, atol=1e-9)
        step = quat.angle_between(q[1:], q[:-1])
        turn = angles(heading[1:], heading[:-1])
        assert np.all(step <= turn + turn**2 + 1e-9)  # twist is a higher-order discretization error


def test_parallel_transport_on_exact_helix_twists_by_minus_torsion() -> None:
    # RMF normal angle theta from the Frenet normal obeys d theta / ds = -torsion
    r, c = 2.0, 0.7
    t = np.linspace(0.0, 4 * np.pi, 4001)
    x = np.stack([r * np.cos(t), c * t, r * np.sin(t)], -1)
    d1 = np.stack([-r * np.sin(t), np.full_like(t, c), r * np.cos(t)], -1)
    normal = np.stack([-np.cos(t), np.zeros_like(t), -np.sin(t)], -1)
    binormal = np.cross(unit(d1), normal)
    w = np.hypot(r, c)
    d2, d3 = (
        -r * np.stack([np.cos(t), 0 * t, np.sin(t)], -1),
        r * np.stack([np.sin(t), 0 * t, -np.cos(t)], -1),
    )
    torsion = np.einsum("i,i", np.cross(d1[0], d2[0]), d3[0]) / np.sum(np.cross(d1[0], d2[0]) ** 2)
    _, y, z = axes(transport_frames(x, d1, up=UP))
    np.testing.assert_allclose(z, unit(d1), atol=1e-12)
    theta = np.unwrap(np.arctan2(np.sum(y * binormal, -1), np.sum(y * normal, -1)))
    np.testing.assert_allclose(theta - theta[0], -torsion * w * t, atol=1e-6)


def test_parallel_transport_has_zero_twist_on_a_planar_curve() -> None:
    level = S_CURVE * np.array([1.0, 0.0, 1.0])  # in the ground plane
    path = SplinePath("catmull_rom", level)
    q = orientation(path, np.linspace(0.0, path.segments, 300))
    _, y, _ = axes(q)
    np.testing.assert_allclose(y, np.broadcast_to(UP, y.shape), atol=1e-12)
    # a plane through the origin with normal n, up = n: up stays n
    n = unit(np.array([1.0, 2.0, -0.5]))
    e1 = unit(np.cross(n, [1.0, 0.0, 0.0]))
    e2 = np.cross(n, e1)
    tilted = SplinePath("bspline", S_CURVE[:, :1] * e1 + S_CURVE[:, 2:] * e2, clamped=True)
    _, y, _ = axes(orientation(tilted, np.linspace(0.0, tilted.segments, 300), up=n))
    np.testing.assert_allclose(y, np.broadcast_to(n, y.shape), atol=1e-12)


@pytest.mark.parametrize("drift", [0.0, 1.0, 4.0])
def test_loop_the_loop_frames_never_flip(drift: float) -> None:
    path = SplinePath("catmull_rom", loop_the_loop(drift))
    motion = sample_motion(path, np.linspace(0.0, 10.0, 1201), duration=10.0)
    heading = unit(tangent(path, motion.parameter))
    turn = angles(heading[1:], heading[:-1])
    top = np.argmax(motion.position[:, 1])
    assert heading[top, 2] < -0.95  # flying backwards over the top

    q = orientation(path, motion.parameter)
    assert_orthonormal(q)
    step = quat.angle_between(q[1:], q[:-1])
    assert np.all(step <= turn * (1 + 1e-6) + 1e-9)  # rotation-minimizing: no extra twist
    _, y, _ = axes(q)
    assert y[top, 1] < -0.9  # upside down at the top of the loop

    ahead = orientation(path, motion.parameter, method="look_ahead", ahead=2.0)
    assert_orthonormal(ahead)
    _, y, z = axes(ahead)
    aim = angles(z[1:], z[:-1])
    step = quat.angle_between(ahead[1:], ahead[:-1])
    assert step.max() < 1.5 * turn.max()  # no jumps, and far from a 180-degree flip
    assert np.all(step <= aim + turn.max())  # the roll near vertical is spread over the cap
    if drift == 0.0:  # a planar loop: up stays in the plane, no roll at all
        assert np.all(step <= aim * (1 + 1e-6) + 1e-9)
    assert y[top, 1] < -0.8  # over the top it stays inverted instead of flipping
    np.testing.assert_allclose(y[[0, -1]], [UP, UP], atol=1e-9)  # level again afterwards


def test_look_ahead_aims_at_the_point_ahead_and_keeps_world_up() -> None:
    path = SplinePath("catmull_rom", helix_points(2, 10, r=4.0, h=1.0))
    u = np.linspace(0.0, path.segments, 200)
    q = orientation(path, u, method="look_ahead", ahead=1.5, forward="-z")
    assert_orthonormal(q)
    x, y, z = axes(q)
    here = position(path, u)
    s = distance(path, u) + 1.5
    total = float(length(path))
    past = np.maximum(s - total, 0.0)[:, None]
    end_dir = unit(tangent(path, float(path.segments)))
    target = at_distance(path, np.minimum(s, total)) + past * end_dir
    np.testing.assert_allclose(-z, unit(target - here), atol=1e-12)
    # up is world up made perpendicular to the aim (the helix climbs gently: outside the cap)
    want_up = unit(UP - np.sum(UP * z, -1, keepdims=True) * z)
    np.testing.assert_allclose(y, want_up, atol=1e-12)
    np.testing.assert_allclose(x[:, 1], 0.0, atol=1e-12)  # no roll: the right axis is level


def test_look_ahead_default_distance_and_closed_paths_wrap() -> None:
    path = SplinePath("bspline", S_CURVE, closed=True)
    total = float(length(path))
    q = orientation(path, [0.0], method="look_ahead")
    _, _, z = axes(q)
    want = unit(at_distance(path, total / 20) - position(path, 0.0))
    np.testing.assert_allclose(z[0], want, atol=1e-12)
    end = orientation(path, [float(path.segments)], method="look_ahead", ahead=1.0)
    start = orientation(path, [0.0], method="look_ahead", ahead=1.0)
    np.testing.assert_allclose(np.abs(np.sum(end * start)), 1.0, atol=1e-12)


def test_forward_minus_z_is_a_half_turn_about_up() -> None:
    path = SplinePath("catmull_rom", UNEVEN)
    u = np.linspace(0, path.segments, 50)
    plus = orientation(path, u)
    minus = orientation(path, u, forward="-z")
    half = quat.from_axis_angle(UP, np.pi)
    np.testing.assert_allclose(
        np.abs(np.sum(quat.multiply(plus, half) * minus, -1)), 1.0, atol=1e-12
    )


def test_frames_of_moving_paths_run_along_time() -> None:
    frames = 30
    pts = loop_the_loop()[None] + np.linspace(0.0, 1.0, frames)[:, None, None] * UP
    path = SplinePath("catmull_rom", pts)
    motion = sample_motion(path, np.linspace(0.0, 3.0, frames), duration=3.0)
    for method in ("parallel", "look_ahead"):
        q = orientation(path, motion.parameter, method=method)
        assert q.shape == (frames, 4)
        assert_orthonormal(q)


# --- degenerate cases -----------------------------------------------------------------------


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_catmull_rom_coincident_control_points(alpha: float) -> None:
    pts = np.array(
        [[0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0], [2, 1, 0], [2, 1, 0], [3, 0, 1]],
        dtype=float,
    )
    path = SplinePath("catmull_rom", pts, alpha=alpha)
    u = np.linspace(0.0, path.segments, 701)
    for f in (position, tangent, second_derivative):
        assert np.all(np.isfinite(f(path, u)))
    np.testing.assert_allclose(position(path, np.arange(len(pts))), pts, atol=1e-14)
    np.testing.assert_allclose(length(path), quad_length(path), rtol=1e-9)
    motion = sample_motion(path, np.linspace(0.0, 1.0, 301), duration=1.0)
    assert np.all(np.isfinite(motion.position)) and np.all(np.isfinite(motion.velocity))
    for method in ("parallel", "look_ahead"):
        assert_orthonormal(orientation(path, motion.parameter, method=method))


def test_coincident_points_nearly_and_exactly_agree() -> None:
    pts = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 1, 0.5]], dtype=float)
    near = pts.copy()
    near[2, 0] += 1e-12
    u = np.linspace(0, 3, 31)
    np.testing.assert_allclose(
        position(SplinePath("catmull_rom", near), u),
        position(SplinePath("catmull_rom", pts), u),
        atol=1e-5,
    )


@pytest.mark.parametrize("up", [(0, 1, 0), (1, 0, 0), (0.3, -2, 5), (0, 0, -1)])
def test_straight_line_frames_are_stable_for_any_up(up: tuple[float, float, float]) -> None:
    a, b = np.array([1.0, 2.0, 3.0]), np.array([4.0, -1.0, 0.5])
    path = SplinePath("catmull_rom", np.linspace(a, b, 5))
    u = np.linspace(0.0, 4.0, 101)
    direction = unit(b - a)
    for method in ("parallel", "look_ahead"):
        q = orientation(path, u, method=method, up=up)
        assert_orthonormal(q)
        _, y, z = axes(q)
        np.testing.assert_allclose(z, np.broadcast_to(direction, z.shape), atol=1e-12)
        np.testing.assert_allclose(y, np.broadcast_to(y[0], y.shape), atol=1e-12)
        np.testing.assert_allclose(y[0], unit(up - np.dot(up, direction) * direction), atol=1e-12)


def test_tangent_parallel_to_up() -> None:
    # a vertical line: no up is defined by the path; frames are finite, level-independent, stable
    path = SplinePath("catmull_rom", [[0, 0, 0], [0, 1, 0], [0, 3, 0]])
    u = np.linspace(0.0, 2.0, 21)
    for method in ("parallel", "look_ahead"):
        q = orientation(path, u, method=method)
        assert_orthonormal(q)
        _, y, z = axes(q)
        np.testing.assert_allclose(z, np.broadcast_to(UP, z.shape), atol=1e-12)
        np.testing.assert_allclose(y, np.broadcast_to(y[0], y.shape), atol=1e-12)
        np.testing.assert_allclose(y[0], [0.0, 0.0, 1.0], atol=1e-12)  # documented fallback
    # straight up, then over to level flight along +Z: up comes out as world up
    climb = SplinePath("catmull_rom", [[0, 0, 0], [0, 1, 0], [0, 2, 0], [0, 3, 1], [0, 3, 3]])
    u = np.linspace(0.0, 4.0, 81)
    for method in ("parallel", "look_ahead"):
        q = orientation(climb, u, method=method, ahead=0.1)
        assert_orthonormal(q)
        _, y, _ = axes(q)
        np.testing.assert_allclose(y[-1], UP, atol=1e-3 if method == "look_ahead" else 1e-12)
        assert np.max(quat.angle_between(q[1:], q[:-1])) < 0.3


def test_transport_frames_with_zero_tangents_take_a_neighbours() -> None:
    x = np.stack([np.zeros(5), np.zeros(5), np.array([0, 0, 1, 2, 2.0])], -1)
    t = np.array([[0, 0, 0], [0, 0, 1], [0, 0, 1], [0, 0, 1], [0, 0, 0.0]])
    q = transport_frames(x, t)
    np.testing.assert_allclose(q, np.broadcast_to(quat.identity(), q.shape), atol=1e-12)
    np.testing.assert_allclose(look_at_frames(t[1:4]), quat.identity((3,)), atol=1e-12)


# --- clips ----------------------------------------------------------------------------------


def test_path_clip_drives_translation_and_rotation() -> None:
    path = SplinePath("catmull_rom", loop_the_loop())
    times = np.arange(0.0, 3.0 + 1e-9, 1 / 60)
    clip = path_clip(
        path, times, target="camera", speed=12.0, orientation="look_ahead", forward="-z", name="fly"
    )
    assert clip.name == "fly" and clip.targets() == ("camera",)
    motion = sample_motion(path, times, speed=12.0)
    move = clip.channel("camera", "translation")
    turn = clip.channel("camera", "rotation")
    assert move is not None and turn is not None
    np.testing.assert_allclose(evaluate(move.track, times), motion.position, atol=1e-12)
    want = orientation(path, motion.parameter, method="look_ahead", forward="-z")
    np.testing.assert_allclose(evaluate(turn.track, times, rotation=True), want, atol=1e-12)
    only = path_clip(path, times, target="drone", duration=3.0, orientation=None)
    assert [c.path for c in only.channels] == ["translation"]


def test_path_clip_with_moving_control_points() -> None:
    times = np.linspace(0.0, 2.0, 121)
    pts = S_CURVE[None] + np.sin(times)[:, None, None] * UP
    clip = path_clip(SplinePath("catmull_rom", pts), times, target="hips", duration=2.0)
    rotation = clip.channel("hips", "rotation")
    assert rotation is not None and rotation.track.values.shape == (121, 4)


# --- validation -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kind", "count", "options"),
    [
        ("catmull_rom", 1, {}),
        ("catmull_rom", 2, {"closed": True}),
        ("bspline", 3, {}),
        ("bspline", 1, {"clamped": True}),
        ("bspline", 2, {"closed": True}),
        ("bezier", 3, {}),
        ("bezier", 5, {}),
    ],
)
def test_too_few_control_points(kind: str, count: int, options: dict) -> None:
    with pytest.raises(ValidationError, match=f"got {count}"):
        SplinePath(kind, RNG.normal(size=(count, 3)), **options)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (
            lambda: SplinePath("spline", S_CURVE),
            "kind: expected one of catmull_rom, bspline, bezier",
        ),
        (lambda: SplinePath("bspline", S_CURVE[:, :2]), r"expected shape \(..., 3\), got \(7, 2\)"),
        (lambda: SplinePath("bspline", S_CURVE[0]), r"expected shape \(..., K, 3\), got \(3,\)"),
        (lambda: SplinePath("bspline", np.where(S_CURVE == 4, np.nan, S_CURVE)), "expected finite"),
        (
            lambda: SplinePath("bspline", np.ones((5, 3))),
            "non-zero length, got all 5 control points",
        ),
        (
            lambda: SplinePath("catmull_rom", S_CURVE, alpha=2.0),
            r"alpha: expected .* \[0, 1\], got 2",
        ),
        (lambda: SplinePath("catmull_rom", S_CURVE, alpha="half"), "alpha: expected a number"),
        (lambda: SplinePath("bezier", UNEVEN, closed=True), "closed: expected closed=False"),
        (lambda: SplinePath("bspline", S_CURVE, closed=True, clamped=True), "no ends"),
        (lambda: SplinePath("catmull_rom", S_CURVE, clamped=True), "'bspline' only"),
    ],
)
def test_bad_paths(make, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        make()


def test_zero_length_path_in_a_batch_names_the_item() -> None:
    pts = np.stack([S_CURVE, np.zeros_like(S_CURVE)])
    with pytest.raises(ValidationError, match=r"batch item \(1,\)"):
        SplinePath("catmull_rom", pts)


PATH = SplinePath("catmull_rom", S_CURVE)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: sample_motion(PATH, [0.0], speed=-1.0), r"speed: expected a positive .*got -1"),
        (lambda: sample_motion(PATH, [0.0], speed=0.0), "speed: expected a positive"),
        (lambda: sample_motion(PATH, [0.0], duration=-2.0), "duration: expected a positive"),
        (lambda: sample_motion(PATH, [0.0]), "exactly one of them, got neither"),
        (lambda: sample_motion(PATH, [0.0], speed=1, duration=1), "got both"),
        (lambda: sample_motion(PATH, [0.0], speed=1, profile="ease"), "profile: expected one of"),
        (lambda: sample_motion(PATH, [0.0], speed=1, profile=3), "got int"),
        (lambda: sample_motion(PATH, [0.0], speed=1, profile=lambda t: 1 - t), "non-decreasing"),
        (lambda: sample_motion(PATH, [0.0], speed=1, profile=lambda t: 2 * t), r"in \[0, 1\]"),
        (lambda: sample_motion(PATH, [np.nan], speed=1), "times: expected finite"),
        (lambda: sample_motion(PATH, [0.0], speed=1, extrapolation="wrap"), "extrapolation"),
        (lambda: sample_motion("path", [0.0], speed=1), "expected a SplinePath, got str"),
        (lambda: position(PATH, [np.inf]), "u: expected finite"),
        (
            lambda: position(SplinePath("bspline", UNEVEN[None].repeat(3, 0)), [0, 1]),
            "broadcasts with the path batch shape",
        ),
        (lambda: at_distance(PATH, [np.nan]), "s: expected finite"),
        (lambda: length(S_CURVE), "expected a SplinePath or ArcLengthTable, got ndarray"),
        (lambda: orientation(PATH, [0, 1], method="frenet"), "method: expected"),
        (lambda: orientation(PATH, [0, 1], forward="+y"), "forward: expected '\\+z' or '-z'"),
        (lambda: orientation(PATH, [0, 1], up=(0, 0, 0)), "up: expected a non-zero vector"),
        (lambda: orientation(PATH, [0, 1], up=(0, 1)), r"expected shape \(..., 3\)"),
        (lambda: orientation(PATH, [0, 1], method="look_ahead", ahead=-1.0), "ahead: expected"),
        (lambda: transport_frames(np.zeros((4, 3)), np.zeros((3, 3))), "shape of positions"),
        (lambda: path_clip(PATH, [[0.0, 1.0]], target="cam", speed=1), "times: expected a 1-D"),
        (lambda: path_clip(PATH, [0.0, 1.0], target="", speed=1), "target: expected"),
        (lambda: path_clip(PATH, [0.0, 1.0], target="cam", speed=1, orientation="up"), "orient"),
        (
            lambda: path_clip(
                SplinePath("bspline", UNEVEN[None].repeat(3, 0)), [0.0, 1.0], target="c", speed=1
            ),
            "one per time",
        ),
        (lambda: path_clip(PATH, [1.0, 0.0], target="cam", speed=1), "strictly increasing"),
        (lambda: arc_length_table(PATH, tolerance=0.0), "tolerance: expected a positive"),
    ],
)
def test_bad_arguments(call, match: str) -> None:
    with pytest.raises(ValidationError, match=match):
        call()


def test_messages_say_expected_and_got() -> None:
    for bad in (
        lambda: SplinePath("bezier", np.ones((2, 3))),
        lambda: sample_motion(PATH, 0, speed=-1),
    ):
        with pytest.raises(ValidationError) as info:
            bad()
        assert "expected" in str(info.value) or "needs" in str(info.value)
        assert "got" in str(info.value)
