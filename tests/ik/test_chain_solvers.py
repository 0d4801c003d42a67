"""CCD, FABRIK and DLS on one chain: random reachable targets, limits, named degenerate cases,
smooth paths. Each case runs once per solver (ids ``[ccd]``, ``[fabrik]``, ``[dls]``) with the
solver's own settings and thresholds in :data:`SOLVERS`; solver-specific tests stay in
``test_ccd``, ``test_fabrik`` and ``test_jacobian``.

Helpers (random chains, scipy reference FK, brute force) come from ``ik_helpers``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from ik_helpers import (
    brute_force_hinge,
    check_lengths,
    circle,
    hinge_chain,
    limits_for,
    naive_fk,
    random_chain,
    random_pose,
    straight,
)

from armatura.errors import ValidationError
from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls
from armatura.ik.limits import Limits, violation
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton


@dataclass(frozen=True)
class Solver:
    solve: Callable[..., IKResult]
    #: extra keyword arguments of ``test_reaches_random_targets``
    reach: dict[str, Any] = field(default_factory=dict)
    #: atol of the effector position and of the error in ``test_unreachable_...``
    unreachable_atol: tuple[float, float] = (1e-9, 1e-9)
    #: ``test_smooth_circle_path`` passes the last frame's positions as ``initial``
    warm_start: bool = False


SOLVERS = {
    # CCD crawls near full extension: 100 iterations reach ~86% here, 1000 all
    "ccd": Solver(ccd, reach={"max_iterations": 1000}),
    "fabrik": Solver(fabrik, warm_start=True),
    # the stretched chain is a singular configuration: DLS approaches it at first order
    "dls": Solver(dls, unreachable_atol=(1e-3, 1e-6)),
}

solvers = pytest.mark.parametrize("solver", list(SOLVERS.values()), ids=list(SOLVERS))


@solvers
def test_reaches_random_targets(solver: Solver) -> None:
    rng = np.random.default_rng(1)
    sk = random_chain(10, rng, along_y=True)
    goal = naive_fk(sk, random_pose(sk, 2000, rng).rotation[:, :9])[:, -1]
    res = solver.solve(sk, random_pose(sk, 2000, rng), range(10), goal, **solver.reach)
    length = np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    assert np.mean(res.error <= 1e-4 * length) >= 0.999
    assert res.reached_fraction >= 0.999
    check_lengths(sk, res)
    np.testing.assert_allclose(
        res.positions[:, 0], np.tile(sk.rest.translation[0], (2000, 1)), atol=1e-12
    )


@solvers
def test_limits_never_violated(solver: Solver) -> None:
    rng = np.random.default_rng(2)
    sk = random_chain(9, rng)
    lim = limits_for(9)
    goal = naive_fk(sk, random_pose(sk, 500, rng).rotation[:, :8])[:, -1]
    res = solver.solve(sk, random_pose(sk, 500, rng), range(9), goal, limits=lim)
    assert violation(res.rotations_local, lim, rest=sk.rest.rotation[:8]).max() <= 1e-9
    check_lengths(sk, res)
    np.testing.assert_array_equal(
        res.reached, res.error <= 1e-4 * np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    )


@pytest.mark.parametrize("goal", [[0.0, -1.0, 0.5], [0.0, 0.5, -1.2], [0.4, 1.0, 1.0]])
@solvers
def test_hinge_excludes_target_closest_feasible(solver: Solver, goal: list[float]) -> None:
    sk, lim = hinge_chain()
    res = solver.solve(sk, sk.rest, [0, 1, 2], goal, limits=lim, max_iterations=300)
    assert not res.reached
    assert res.error <= brute_force_hinge(sk, lim, np.array(goal)) + 2e-3
    assert violation(res.rotations_local, lim).max() <= 1e-9


@solvers
def test_target_at_root(solver: Solver) -> None:
    sk = straight()
    res = solver.solve(sk, sk.rest, [0, 1, 2, 3], [0.0, 0.0, 0.0])
    assert res.reached and np.all(np.isfinite(res.rotations_local))
    check_lengths(sk, res)


@solvers
def test_zero_length_bone(solver: Solver) -> None:
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValidationError, match="non-zero length"):
        solver.solve(sk, sk.rest, [0, 1, 2], [0.0, 0.5, 0.5])


@pytest.mark.parametrize("goal", [[0.0, 1.5, 0.0], [0.0, -2.0, 0.0], [1.0, 1.0, 0.5]])
@solvers
def test_collinear_chain(solver: Solver, goal: list[float]) -> None:
    sk = straight()
    res = solver.solve(sk, sk.rest, [0, 1, 2, 3], goal)
    assert res.reached
    check_lengths(sk, res)


@solvers
def test_nan_target(solver: Solver) -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="target"):
        solver.solve(sk, sk.rest, [0, 1, 2, 3], [0.0, np.nan, 0.0])


@solvers
def test_unreachable_stretches_toward_target(solver: Solver) -> None:
    sk = straight()
    goal = np.array([[4.0, 3.0, 0.0], [0.0, 0.0, -9.0]])
    res = solver.solve(sk, sk.rest, [0, 1, 2, 3], goal)
    assert not res.reached.any()
    unit = goal / np.linalg.norm(goal, axis=-1, keepdims=True)
    atol_position, atol_error = solver.unreachable_atol
    np.testing.assert_allclose(res.positions[:, -1], 3.0 * unit, atol=atol_position)
    np.testing.assert_allclose(res.error, np.linalg.norm(goal, axis=-1) - 3.0, atol=atol_error)


@solvers
def test_smooth_circle_path(solver: Solver) -> None:
    """500 frames round a circle, each frame started from the last: the largest joint-angle
    change between frames stays below 10x the target's angular step (2 pi / 500), no flips."""
    rng = np.random.default_rng(3)
    sk = Skeleton.from_offsets(
        [f"j{i}" for i in range(6)],
        np.arange(6) - 1,
        np.r_[[[0, 0, 0]], np.tile([[0, 0.6, 0]], (5, 1))],
    )
    path = circle(500)
    pose = random_pose(sk, 1, rng, spread=0.3)[0]
    previous = None
    step = 2 * np.pi / 500
    for k, goal in enumerate(path):
        if solver.warm_start:
            initial = None if previous is None else previous.positions
            res = solver.solve(sk, pose, range(6), goal, initial=initial)
        else:
            res = solver.solve(sk, pose, range(6), goal)
        assert res.reached
        if previous is not None:
            change = quat.angle_between(previous.rotations_local, res.rotations_local)
            assert change.max() < 10 * step, f"frame {k}: {change.max()}"
            assert np.all(quat.dot(previous.rotations_local, res.rotations_local) > 0)
        rot = pose.rotation.copy()
        rot[:5] = res.rotations_local
        pose = Pose(pose.translation, rot, pose.scale)
        previous = res


@solvers
def test_broadcasts_pose_and_targets(solver: Solver) -> None:
    rng = np.random.default_rng(4)
    sk = random_chain(4, rng)
    pose = random_pose(sk, 3, rng)
    goal = rng.normal(size=(5, 1, 3))
    res = solver.solve(sk, pose, ["j0", "j1", "j2", "j3"], goal)
    assert res.rotations_local.shape == (5, 3, 3, 4)
    assert res.positions.shape == (5, 3, 4, 3)
    assert res.iterations.shape == (5, 3)


@solvers
def test_bad_arguments(solver: Solver) -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="child"):
        solver.solve(sk, sk.rest, [0, 2, 3], [0, 1, 0])
    with pytest.raises(ValidationError, match="limits"):
        solver.solve(sk, sk.rest, [0, 1, 2, 3], [0, 1, 0], limits=Limits.from_joints([None]))
