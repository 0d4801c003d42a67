"""DLS: random reachable targets, limits, named degenerate cases, smooth paths.

Helpers (random chains, scipy reference FK, brute force) come from ``test_fabrik``.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_fabrik import (
    brute_force_hinge,
    check_lengths,
    circle,
    hinge_chain,
    limits_for,
    naive_fk,
    random_chain,
    random_pose,
    straight,
    y_tree,
)

from armatura.errors import ValidationError
from armatura.ik.jacobian import dls
from armatura.ik.limits import JointLimit, Limits, violation
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model


def test_dls_reaches_random_targets() -> None:
    rng = np.random.default_rng(1)
    sk = random_chain(10, rng, along_y=True)
    goal = naive_fk(sk, random_pose(sk, 2000, rng).rotation[:, :9])[:, -1]
    res = dls(sk, random_pose(sk, 2000, rng), range(10), goal)
    length = np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    assert np.mean(res.error <= 1e-4 * length) >= 0.999
    assert res.reached_fraction >= 0.999
    check_lengths(sk, res)
    np.testing.assert_allclose(
        res.positions[:, 0], np.tile(sk.rest.translation[0], (2000, 1)), atol=1e-12
    )


def test_dls_limits_never_violated() -> None:
    rng = np.random.default_rng(2)
    sk = random_chain(9, rng)
    lim = limits_for(9)
    goal = naive_fk(sk, random_pose(sk, 500, rng).rotation[:, :8])[:, -1]
    res = dls(sk, random_pose(sk, 500, rng), range(9), goal, limits=lim)
    assert violation(res.rotations_local, lim, rest=sk.rest.rotation[:8]).max() <= 1e-9
    check_lengths(sk, res)
    np.testing.assert_array_equal(
        res.reached, res.error <= 1e-4 * np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    )


@pytest.mark.parametrize("goal", [[0.0, -1.0, 0.5], [0.0, 0.5, -1.2], [0.4, 1.0, 1.0]])
def test_dls_hinge_excludes_target_closest_feasible(goal: list[float]) -> None:
    sk, lim = hinge_chain()
    res = dls(sk, sk.rest, [0, 1, 2], goal, limits=lim, max_iterations=300)
    assert not res.reached
    assert res.error <= brute_force_hinge(sk, lim, np.array(goal)) + 2e-3
    assert violation(res.rotations_local, lim).max() <= 1e-9


def test_dls_target_at_root() -> None:
    sk = straight()
    res = dls(sk, sk.rest, [0, 1, 2, 3], [0.0, 0.0, 0.0])
    assert res.reached and np.all(np.isfinite(res.rotations_local))
    check_lengths(sk, res)


def test_dls_zero_length_bone() -> None:
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValidationError, match="non-zero length"):
        dls(sk, sk.rest, [0, 1, 2], [0.0, 0.5, 0.5])


@pytest.mark.parametrize("goal", [[0.0, 1.5, 0.0], [0.0, -2.0, 0.0], [1.0, 1.0, 0.5]])
def test_dls_collinear_chain(goal: list[float]) -> None:
    sk = straight()
    res = dls(sk, sk.rest, [0, 1, 2, 3], goal)
    assert res.reached
    check_lengths(sk, res)


def test_dls_nan_target() -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="target"):
        dls(sk, sk.rest, [0, 1, 2, 3], [0.0, np.nan, 0.0])


def test_dls_unreachable_stretches_toward_target() -> None:
    sk = straight()
    goal = np.array([[4.0, 3.0, 0.0], [0.0, 0.0, -9.0]])
    res = dls(sk, sk.rest, [0, 1, 2, 3], goal)
    assert not res.reached.any()
    unit = goal / np.linalg.norm(goal, axis=-1, keepdims=True)
    # the stretched chain is a singular configuration: DLS approaches it at first order
    np.testing.assert_allclose(res.positions[:, -1], 3.0 * unit, atol=1e-3)
    np.testing.assert_allclose(res.error, np.linalg.norm(goal, axis=-1) - 3.0, atol=1e-6)


def test_dls_smooth_circle_path() -> None:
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
        res = dls(sk, pose, range(6), goal)
        assert res.reached
        if previous is not None:
            change = quat.angle_between(previous.rotations_local, res.rotations_local)
            assert change.max() < 10 * step, f"frame {k}: {change.max()}"
            assert np.all(quat.dot(previous.rotations_local, res.rotations_local) > 0)
        rot = pose.rotation.copy()
        rot[:5] = res.rotations_local
        pose = Pose(pose.translation, rot, pose.scale)
        previous = res


def test_dls_broadcasts_pose_and_targets() -> None:
    rng = np.random.default_rng(4)
    sk = random_chain(4, rng)
    pose = random_pose(sk, 3, rng)
    goal = rng.normal(size=(5, 1, 3))
    res = dls(sk, pose, ["j0", "j1", "j2", "j3"], goal)
    assert res.rotations_local.shape == (5, 3, 3, 4)
    assert res.positions.shape == (5, 3, 4, 3)
    assert res.iterations.shape == (5, 3)


def test_dls_bad_arguments() -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="child"):
        dls(sk, sk.rest, [0, 2, 3], [0, 1, 0])
    with pytest.raises(ValidationError, match="limits"):
        dls(sk, sk.rest, [0, 1, 2, 3], [0, 1, 0], limits=Limits.from_joints([None]))


def test_dls_two_goals() -> None:
    """Two arms off one spine, one goal each: shared joints serve both goals."""
    rng = np.random.default_rng(7)
    sk = y_tree()
    goal = local_to_model(sk, random_pose(sk, 1000, rng, spread=0.5))[..., :3, 3]
    chains = [sk.chain("root", "l3"), sk.chain("root", "r3")]
    start = random_pose(sk, 1000, rng, spread=0.5)
    res = dls(sk, start, chains, goal[:, [5, 8]], max_iterations=300)  # 87% in 100
    assert res.rotations_local.shape == (1000, 7, 4)
    assert res.positions.shape == (1000, 9, 3)
    assert res.reached_fraction >= 0.95
    r = res.reached
    np.testing.assert_allclose(res.positions[r][:, [5, 8]], goal[r][:, [5, 8]], atol=1e-3)
    with pytest.raises(ValidationError, match="targets"):
        dls(sk, sk.rest, chains, goal[:, 5])


def test_dls_hinge_uses_one_dof() -> None:
    """A hinge chain reaches targets in its plane and stays a pure hinge rotation."""
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 0.8, 0]])
    hinge = JointLimit("hinge", axis=(1, 0, 0), min_angle=-2.0, max_angle=2.0)
    lim = Limits.from_joints([hinge, hinge])
    a = np.linspace(0.2, 1.2, 50)
    goal = np.stack([np.zeros_like(a), 1.2 * np.cos(a), 1.2 * np.sin(a)], axis=-1)
    res = dls(sk, sk.rest, [0, 1, 2], goal, limits=lim)
    assert res.reached.all()
    np.testing.assert_allclose(res.rotations_local[..., 1:3], 0.0, atol=1e-12)
