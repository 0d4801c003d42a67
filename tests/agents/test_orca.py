"""ORCA lines and linear programs against independent references: the velocity obstacle's
geometry sampled in the test, scipy's optimizers, and RVO2 itself (pyrvo) when installed."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog, minimize

from armatura.agents.crowd import CrowdParams, CrowdState, step
from armatura.agents.obstacles import Obstacles
from armatura.agents.orca import agent_lines
from armatura.agents.orca_lp import linear_program2, linear_program3


def _in_vo(v: np.ndarray, rel_p: np.ndarray, r: float, tau: float) -> np.ndarray:
    """Whether relative velocities ``v (..., 2)`` collide within ``tau``: min over t in
    [0, tau] of |t v - p| < r (the definition of the truncated velocity obstacle)."""
    vv = np.einsum("...k,...k->...", v, v)
    t = np.clip(np.einsum("...k,k->...", v, rel_p) / np.maximum(vv, 1e-300), 0.0, tau)
    gap = t[..., None] * v - rel_p
    return np.einsum("...k,...k->...", gap, gap) < r * r


def _u_reference(rel_v: np.ndarray, rel_p: np.ndarray, r: float, tau: float) -> np.ndarray:
    """The smallest change of ``rel_v`` that crosses the VO boundary: the first membership flip
    along sampled rays, on a coarse grid and then a fine one around its best ray."""
    inside = _in_vo(rel_v, rel_p, r, tau)

    def first_flip(angles: np.ndarray, radii: np.ndarray) -> tuple[float, float]:
        dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)
        pts = rel_v + radii[:, None, None] * dirs[None]
        flip = _in_vo(pts, rel_p, r, tau) != inside
        first = np.where(flip.any(axis=0), flip.argmax(axis=0), len(radii) - 1)
        best = int(np.argmin(radii[first]))
        return float(angles[best]), float(radii[first[best]])

    top = 3.0 * (np.linalg.norm(rel_v) + np.linalg.norm(rel_p) / tau)
    radii = np.linspace(0.0, top, 1500)
    angle, rho = first_flip(np.linspace(0.0, 2 * np.pi, 1440, endpoint=False), radii)
    step_r = radii[1]
    _, rho = first_flip(
        np.linspace(0.0, 2 * np.pi, 2880, endpoint=False),
        np.linspace(max(rho - 2 * step_r, 0.0), rho + step_r, 1000),
    )
    return rho * np.array([np.cos(angle), np.sin(angle)])


@pytest.mark.parametrize(
    ("p_b", "v_a", "v_b"),
    [
        ((3.0, 0.0), (1.0, 0.0), (-0.2, 0.0)),  # head-on: the cut-off circle
        ((3.0, 0.5), (1.2, 0.1), (-0.9, 0.0)),  # oblique: a leg
        ((2.0, -1.0), (0.3, 0.4), (0.0, 0.2)),  # diverging: outside the VO
        ((1.5, 1.5), (1.0, 1.0), (0.0, 0.0)),  # approaching a standing agent
    ],
)
def test_orca_half_plane_matches_velocity_obstacle_geometry(p_b, v_a, v_b) -> None:
    r_a, r_b, tau = 0.3, 0.4, 2.0
    pos = np.array([[0.0, 0.0], p_b])
    vel = np.array([v_a, v_b])
    point, direction = agent_lines(
        pos,
        vel,
        np.array([r_a, r_b]),
        np.array([[1], [0]]),
        np.full((2, 1), 0.5),
        time_horizon=tau,
        dt=0.1,
    )
    rel_p, rel_v = pos[1] - pos[0], vel[0] - vel[1]
    u_ref = _u_reference(rel_v, rel_p, r_a + r_b, tau)
    u = 2.0 * (point[0, 0] - vel[0])  # reciprocal: A takes half of u
    # u is the shortest way to the VO boundary: its length is the sampled minimum, and
    # rel_v + u lies on the boundary (membership flips across it)
    assert np.linalg.norm(u) == pytest.approx(np.linalg.norm(u_ref), abs=2e-4)
    n_out = (
        u / np.linalg.norm(u) if _in_vo(rel_v, rel_p, r_a + r_b, tau) else -u / np.linalg.norm(u)
    )
    assert _in_vo(rel_v + u - 1e-3 * n_out, rel_p, r_a + r_b, tau)
    assert not _in_vo(rel_v + u + 1e-3 * n_out, rel_p, r_a + r_b, tau)
    d = direction[0, 0]
    assert np.linalg.norm(d) == pytest.approx(1.0)
    assert abs(d @ u) <= 1e-9 * max(np.linalg.norm(u), 1.0)
    # the permitted side (left of the direction) points out of the VO: relVel + u + eps n is free
    left = np.array([-d[1], d[0]])
    assert not _in_vo(rel_v + u + 0.05 * left, rel_p, r_a + r_b, tau)


def test_orca_full_responsibility_for_non_yielding() -> None:
    pos = np.array([[0.0, 0.0], [3.0, 0.0]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    rad = np.array([0.3, 0.4])
    half, _ = agent_lines(
        pos, vel, rad, np.array([[1], [0]]), np.full((2, 1), 0.5), time_horizon=2.0, dt=0.1
    )
    full, _ = agent_lines(
        pos, vel, rad, np.array([[1], [0]]), np.full((2, 1), 1.0), time_horizon=2.0, dt=0.1
    )
    np.testing.assert_allclose(full[0, 0] - vel[0], 2.0 * (half[0, 0] - vel[0]))


def _random_lines(rng: np.random.Generator, m: int, n: int, spread: float):
    angles = rng.uniform(0, 2 * np.pi, (m, n))
    normal = np.stack([np.cos(angles), np.sin(angles)], -1)  # permitted: n . v >= n . p
    offset = rng.uniform(-spread, spread, (m, n))
    points = normal * offset[..., None]
    directions = np.stack([normal[..., 1], -normal[..., 0]], -1)
    return points, directions, normal, offset


def test_linear_program2_matches_scipy_minimize() -> None:
    rng = np.random.default_rng(7)
    m, n = 60, 6
    points, dirs, normal, offset = _random_lines(rng, m, n, 1.0)
    points -= normal * 1.5  # shift lines back so that the origin is always feasible
    offset = offset - 1.5
    radius = rng.uniform(0.5, 2.5, m)
    opt = rng.normal(0, 2.0, (m, 2))
    res, fail = linear_program2(points, dirs, np.ones((m, n), bool), radius, opt)
    assert np.all(fail == n)
    for i in range(m):
        cons = [
            {"type": "ineq", "fun": lambda v, i=i: normal[i] @ v - offset[i]},
            {"type": "ineq", "fun": lambda v, i=i: radius[i] ** 2 - v @ v},
        ]
        ref = minimize(
            lambda v, i=i: np.sum((v - opt[i]) ** 2),
            np.zeros(2),
            constraints=cons,
            method="SLSQP",
            options={"ftol": 1e-12, "maxiter": 200},
        )
        np.testing.assert_allclose(res[i], ref.x, atol=1e-4)


def test_linear_program2_direction_matches_linprog() -> None:
    rng = np.random.default_rng(3)
    m, n = 40, 7
    points, dirs, normal, offset = _random_lines(rng, m, n, 0.3)
    # box the feasible set well inside the disc so that linprog's polygon is the whole story
    radius = np.full(m, 10.0)
    goal = rng.normal(size=(m, 2))
    goal /= np.linalg.norm(goal, axis=1)[:, None]
    box_n = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], float)
    box_p = -2.0 * box_n
    bp = np.concatenate([points, np.broadcast_to(box_p, (m, 4, 2))], 1)
    bd = np.concatenate(
        [dirs, np.broadcast_to(np.stack([box_n[:, 1], -box_n[:, 0]], -1), (m, 4, 2))], 1
    )
    res, fail = linear_program2(bp, bd, np.ones((m, n + 4), bool), radius, goal, direction_opt=True)
    for i in range(m):
        a_ub = -np.concatenate([normal[i], box_n])
        b_ub = -np.concatenate([offset[i], np.full(4, -2.0)])
        ref = linprog(-goal[i], A_ub=a_ub, b_ub=b_ub, bounds=[(None, None)] * 2)
        if fail[i] == n + 4:
            assert ref.status == 0
            assert goal[i] @ res[i] == pytest.approx(-ref.fun, abs=1e-6)
        else:
            assert ref.status == 2  # infeasible for scipy as well


def _max_violation_reference(normal, offset, hard, radius) -> float:
    """Epigraph LP: min t s.t. n.p - n.v <= t (soft lines), <= 0 (hard), v in the disc
    (a 720-gon inside it)."""
    k = 720
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    disc_n = np.stack([np.cos(a), np.sin(a)], 1)
    rows, rhs = [], []
    for j, (nn, off) in enumerate(zip(normal, offset, strict=True)):
        rows.append([-nn[0], -nn[1], 0.0 if j < hard else -1.0])
        rhs.append(-off)
    for nn in disc_n:
        rows.append([nn[0], nn[1], 0.0])
        rhs.append(radius * np.cos(np.pi / k))
    res = linprog(
        [0, 0, 1],
        A_ub=np.array(rows),
        b_ub=np.array(rhs),
        bounds=[(None, None), (None, None), (0, None)],
    )
    assert res.status == 0
    return float(res.fun)


@pytest.mark.parametrize("hard", [0, 2])
def test_linear_program3_minimizes_max_violation(hard: int) -> None:
    rng = np.random.default_rng(11 + hard)
    m, n = 30, 8
    angles = rng.uniform(0, 2 * np.pi, (m, n))
    angles[:, :hard] = rng.uniform(0, 0.5, (m, hard))  # hard lines compatible with each other
    normal = np.stack([np.cos(angles), np.sin(angles)], -1)
    offset = rng.uniform(0.2, 1.0, (m, n))  # permitted: n . v >= offset, all around: infeasible
    offset[:, :hard] = -0.2
    points = normal * offset[..., None]
    dirs = np.stack([normal[..., 1], -normal[..., 0]], -1)
    radius = np.full(m, 1.5)
    active = np.ones((m, n), bool)
    res, fail = linear_program2(points, dirs, active, radius, np.zeros((m, 2)))
    stuck = fail < n
    assert stuck.sum() > m // 2
    out = linear_program3(
        points[stuck], dirs[stuck], active[stuck], hard, fail[stuck], radius[stuck], res[stuck]
    )
    for v, nn, off in zip(out, normal[stuck], offset[stuck], strict=True):
        got = np.max(off[hard:] - nn[hard:] @ v)
        assert np.all(off[:hard] - nn[:hard] @ v <= 1e-6)
        assert np.linalg.norm(v) <= 1.5 + 1e-9
        assert got == pytest.approx(_max_violation_reference(nn, off, hard, 1.5), abs=2e-4)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_linear_program2_result_is_feasible(seed: int) -> None:
    rng = np.random.default_rng(seed)
    points, dirs, normal, offset = _random_lines(rng, 1, 8, 1.0)
    res, fail = linear_program2(
        points, dirs, np.ones((1, 8), bool), np.ones(1), rng.normal(size=(1, 2))
    )
    if fail[0] == 8:
        assert np.all(normal[0] @ res[0] >= offset[0] - 1e-9)
        assert np.linalg.norm(res[0]) <= 1 + 1e-9


@pytest.mark.parametrize("with_obstacles", [False, True])
def test_step_velocities_match_rvo2(with_obstacles: bool) -> None:
    """One step of armatura and of RVO2 (pyrvo) on the same random dense state."""
    pyrvo = pytest.importorskip("pyrvo", reason="pyrvo (RVO2's Python binding) is not installed")
    rng = np.random.default_rng(5 + with_obstacles)
    n = 60
    p = rng.uniform(-3.0, 3.0, (n, 2))
    polys = [
        np.array([[-0.75, -0.75], [0.75, -0.75], [0.75, 0.75], [-0.75, 0.75]]),
        np.array([[2.0, 1.0], [3.0, 1.5], [2.5, 2.5], [2.6, 1.6]]),
    ]
    obs = Obstacles.from_polygons(polys) if with_obstacles else None
    if obs is not None:
        p = p[~obs.contains(p)]
        n = len(p)
    v = rng.normal(0.0, 1.0, (n, 2))
    pref = rng.normal(0.0, 1.2, (n, 2))
    sim = pyrvo.RVOSimulator(0.1, 10.0, 100, 2.0, 1.0, 0.25, 2.0)
    for q, w, pv in zip(p, v, pref, strict=True):
        i = sim.add_agent((float(q[0]), float(q[1])))
        sim.set_agent_velocity(i, (float(w[0]), float(w[1])))
        sim.set_agent_pref_velocity(i, (float(pv[0]), float(pv[1])))
    if obs is not None:
        for poly in polys:
            sim.add_obstacle([(float(a), float(b)) for a, b in poly])
        sim.process_obstacles()
    sim.do_step()
    ref = np.array([[sim.get_agent_velocity(i).x, sim.get_agent_velocity(i).y] for i in range(n)])
    state = CrowdState(
        positions=p,
        velocities=v,
        radii=np.full(n, 0.25),
        preferred_speeds=np.full(n, 1.3),
        max_speeds=np.full(n, 2.0),
        goals=p,
        yields=np.ones(n, bool),
    )
    params = CrowdParams(neighbor_distance=10.0, max_neighbors=100, separation_iterations=0)
    out = step(state, 0.1, params, preferred=pref, obstacles=obs)
    err = np.linalg.norm(out.velocities - ref, axis=1)
    assert np.median(err) < 1e-5  # RVO2 computes in float32
    assert np.quantile(err, 0.95) < 1e-3
