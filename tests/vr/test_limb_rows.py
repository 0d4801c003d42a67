"""Both arms and both legs solved in one two-bone call on their stacked rows
(:func:`armatura.vr.solver_limbs.chain_ik_rows`) give what one call per limb gives, to the
bit, whatever each limb's chain, tolerance and soft reach."""

from __future__ import annotations

import numpy as np

from armatura.math import quat
from armatura.vr.solver_limbs import LimbGoal, chain_ik_batch, chain_ik_rows


def _limb(rng: np.random.Generator, n: int, soft_side: float) -> tuple:
    parent = (quat.normalize(rng.normal(size=(n, 4))), rng.normal(size=(n, 3)))
    offsets = np.array([[0.1, 0.0, 0.0], [0.0, -0.3, 0.02], [0.0, -0.28, 0.0]])
    offsets = offsets * (1.0 + soft_side) + rng.normal(size=(3, 3)) * 0.01
    rotations = quat.normalize(np.array([[0, 0, 0, 1.0]] * 3) + rng.normal(size=(3, 4)) * 0.1)
    reach = float(np.linalg.norm(offsets[1]) + np.linalg.norm(offsets[2]))
    # targets inside, near and beyond the reach; poles anywhere
    target = parent[1] + rng.normal(size=(n, 3)) * reach * 0.7
    pole = parent[1] + rng.normal(size=(n, 3))
    return parent, LimbGoal(offsets, rotations, target, pole)


def test_stacked_limbs_equal_one_call_each() -> None:
    rng = np.random.default_rng(4)
    n = 37
    settings = [(1e-4, 0.0), (None, 0.0), (2e-7, 0.05), (3e-7, 0.1)]  # None: the default
    limbs = [_limb(rng, n, k * 0.1) for k in range(4)]
    together = chain_ik_rows([p for p, _ in limbs], [g for _, g in limbs],
                             [t for t, _ in settings], [s for _, s in settings])  # fmt: skip
    for (parent, goal), (tol, soft), got in zip(limbs, settings, together, strict=True):
        alone = chain_ik_batch(*parent, *goal, tolerance=tol, soft=soft)
        np.testing.assert_array_equal(got.rotations_local, alone.rotations_local)
        np.testing.assert_array_equal(got.reached, alone.reached)
    # the soft reach did something: a soft row differs from the same row solved hard
    parent, goal = limbs[3]
    hard = chain_ik_batch(*parent, *goal, tolerance=3e-7, soft=0.0)
    assert np.abs(hard.rotations_local - together[3].rotations_local).max() > 1e-6
