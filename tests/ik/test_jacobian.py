"""DLS-specific tests: several goals at once, hinge dofs.

The cases DLS shares with CCD and FABRIK are in ``test_chain_solvers``; helpers come from
``ik_helpers``.
"""

from __future__ import annotations

import numpy as np
import pytest
from ik_helpers import random_pose, y_tree

from armatura.errors import ValidationError
from armatura.ik.jacobian import dls
from armatura.ik.limits import JointLimit, Limits
from armatura.skeleton import Skeleton, local_to_model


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
