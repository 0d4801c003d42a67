"""The compiled crowd kernels (armatura.agents._orca_numba) against the numpy path they stand
behind: the same neighbours as the k-d tree, the same velocities and positions to rounding,
free and jammed, with obstacles, a player and personal-space margins."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from scipy.spatial import cKDTree

from armatura import _kernels
from armatura.agents import orca
from armatura.agents.crowd import CrowdParams, CrowdState, _neighbors, _separate, step
from armatura.agents.obstacles import Obstacles
from armatura.agents.personal_space import Spaces

pytest.importorskip("numba")


@pytest.fixture
def engines() -> Iterator[None]:
    yield
    _kernels.use("auto")


@pytest.fixture(params=["serial", "parallel"])
def driver(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The compiled ORCA step on one thread, or split over three ranges of agents (the
    parallel driver, which a step takes only from PARALLEL_MINIMUM agents on an idle core)."""
    if request.param == "parallel":
        monkeypatch.setattr(orca, "PARALLEL_MINIMUM", 0)
        monkeypatch.setattr(_kernels, "parallel", lambda: True)
        monkeypatch.setattr(_kernels, "threads", lambda count=None: 3)
    return str(request.param)


def _both(fn):  # type: ignore[no-untyped-def]
    _kernels.use("numpy")
    ref = fn()
    _kernels.use("numba")
    got = fn()
    return ref, got


def _crowd(n: int, spacing: float, seed: int) -> CrowdState:
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    p = (grid - side / 2) * spacing + rng.uniform(-0.05, 0.05, (n, 2))
    state = CrowdState.create(p, -p * 2.0 + rng.normal(0, 0.3, (n, 2)))
    return state


def test_neighbours_match_the_kd_tree(engines: None) -> None:
    rng = np.random.default_rng(4)
    for n, span in ((300, 12.0), (500, 200.0), (100, 2.0)):
        p = rng.uniform(-span, span, (n, 2))
        state = CrowdState.create(p, p)
        params = CrowdParams(max_neighbors=10, neighbor_distance=5.0)
        (ri, rv), (gi, gv) = _both(lambda s=state, q=params: _neighbors(s, q))
        np.testing.assert_array_equal(rv, gv)
        np.testing.assert_array_equal(np.where(rv, ri, -1), np.where(gv, gi, -1))
        # and the k-d tree's own answer: the nearest within range, nearest first
        d, i = cKDTree(p).query(p, k=11, distance_upper_bound=5.0)
        want = np.where(np.isfinite(d[:, 1:]), i[:, 1:], -1)
        np.testing.assert_array_equal(np.where(gv, gi, -1), want)


@pytest.mark.parametrize("spacing", [1.2, 0.55])  # free flow, and a jam (bodies 0.5 m wide)
def test_steps_match_numpy(engines: None, driver: str, spacing: float) -> None:
    state = _crowd(400, spacing, 1)
    params = CrowdParams()

    def run() -> CrowdState:
        s = state
        for _ in range(6):
            s = step(s, 0.1, params)
        return s

    ref, got = _both(run)
    np.testing.assert_allclose(got.positions, ref.positions, atol=1e-9)
    np.testing.assert_allclose(got.velocities, ref.velocities, atol=1e-9)


def test_steps_match_numpy_with_walls_player_and_spaces(engines: None, driver: str) -> None:
    state = _crowd(150, 0.8, 2)
    n = state.count
    yields = np.ones(n, dtype=bool)
    yields[0] = False  # a player, never yielding
    state = CrowdState.create(state.positions, state.goals, yields=yields)
    room = np.array([[-9.0, -9.0], [-9.0, 9.0], [9.0, 9.0], [9.0, -9.0]])  # clockwise: inside
    pillar = np.array([[2.0, 2.0], [3.0, 2.0], [3.0, 3.0], [2.0, 3.0]])
    obstacles = Obstacles.from_polygons([room, pillar])
    spaces = Spaces.uniform(n, 0.1).with_row(
        0, side=0.5, back=0.5, front=0.5, anticipation=0.5, horizon=4.0
    )

    ahead = np.zeros(n, dtype=bool)
    ahead[5::9] = True  # some with the right of way

    def run() -> CrowdState:
        s = state
        for k in range(6):
            s = step(s, 0.1, CrowdParams(), obstacles=obstacles, spaces=spaces,
                     right_of_way=ahead if k % 2 else None)  # fmt: skip
        return s

    ref, got = _both(run)
    np.testing.assert_allclose(got.positions, ref.positions, atol=1e-9)
    np.testing.assert_allclose(got.velocities, ref.velocities, atol=1e-9)


def test_separation_matches_numpy(engines: None) -> None:
    state = _crowd(300, 0.42, 3)  # every neighbour overlapping
    _kernels.use("numpy")
    nb, valid = _neighbors(state, CrowdParams())
    ref, got = _both(lambda: _separate(state.positions, state, nb, valid, 1000))
    np.testing.assert_allclose(got, ref, atol=1e-9)
    moved = np.abs(ref - state.positions).max()
    assert moved > 0.01  # it did push them apart
