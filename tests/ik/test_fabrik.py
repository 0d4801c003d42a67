"""FABRIK-specific tests: the ``initial`` argument and the tree solver.

The cases FABRIK shares with CCD and DLS are in ``test_chain_solvers``; helpers come from
``ik_helpers``.
"""

from __future__ import annotations

import numpy as np
import pytest
from ik_helpers import random_pose, straight, y_tree

from armatura.errors import ValidationError
from armatura.ik.fabrik import fabrik
from armatura.ik.fabrik_tree import fabrik_tree
from armatura.ik.limits import JointLimit, Limits, violation
from armatura.skeleton import Pose, local_to_model


def test_fabrik_bad_initial() -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="initial"):
        fabrik(sk, sk.rest, [0, 1, 2, 3], [0, 1, 0], initial=np.zeros((3, 3)))


def full_pose(pose: Pose, joints: list[int], rotations: np.ndarray) -> Pose:
    rot = np.broadcast_to(pose.rotation, (*rotations.shape[:-2], *pose.rotation.shape[-2:])).copy()
    rot[..., joints, :] = rotations
    t = np.broadcast_to(pose.translation, (*rot.shape[:-1], 3))
    return Pose(t, rot, np.ones(t.shape))


def test_fabrik_tree_two_effectors() -> None:
    rng = np.random.default_rng(5)
    sk = y_tree()
    goal = local_to_model(sk, random_pose(sk, 1000, rng, spread=0.5))[..., :3, 3]
    start = random_pose(sk, 1000, rng, spread=0.5)
    # two coupled goals converge linearly: ~60% in 100 iterations, ~89% in 300, 99% in 1000
    res = fabrik_tree(
        sk, start, {"l3": goal[:, 5], "r3": goal[:, 8]}, root="root", max_iterations=300
    )
    assert res.rotations_local.shape == (1000, 7, 4)  # root spine chest l1 l2 r1 r2
    assert res.positions.shape == (1000, 9, 3)
    assert res.reached_fraction >= 0.85
    model = local_to_model(sk, full_pose(start, [0, 1, 2, 3, 4, 6, 7], res.rotations_local))
    np.testing.assert_allclose(model[..., :9, :3, 3], res.positions, atol=1e-9)
    reached = res.reached
    np.testing.assert_allclose(res.positions[reached, 5], goal[reached, 5], atol=1e-3)


def test_fabrik_tree_limits_and_errors() -> None:
    rng = np.random.default_rng(6)
    sk = y_tree()
    hinge = JointLimit("hinge", axis=(0, 0, 1), min_angle=-0.5, max_angle=0.5)
    lim = Limits.from_joints(
        [
            None,
            hinge,
            JointLimit("ball", axis=(0, 1, 0), swing=(0.3, 0.3)),
            None,
            hinge,
            None,
            hinge,
            None,
            None,
            None,
        ]
    )
    goal = rng.normal(size=(200, 3)) * 2
    res = fabrik_tree(sk, sk.rest, {5: goal, 8: -goal}, limits=lim)
    solved = [0, 1, 2, 3, 4, 6, 7]
    assert (
        violation(res.rotations_local, lim.select(solved), rest=sk.rest.rotation[solved]).max()
        <= 1e-9
    )
    with pytest.raises(ValidationError, match="target"):
        fabrik_tree(sk, sk.rest, {5: [0.0, np.nan, 0.0]})
    with pytest.raises(ValidationError, match="descendant"):
        fabrik_tree(sk, sk.rest, {5: [0.0, 1.0, 0.0]}, root="r1")
