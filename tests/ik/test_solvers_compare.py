"""CCD, FABRIK and DLS on the same chain and targets: all reach; iterations and time printed.

Run with ``-s`` to see the table (bench/ik.py runs the 10,000-target version).
"""

from __future__ import annotations

import time

import numpy as np
from ik_helpers import naive_fk, random_chain, random_pose

from armatura.ik.ccd import ccd
from armatura.ik.fabrik import fabrik
from armatura.ik.jacobian import dls


def test_solvers_compare() -> None:
    rng = np.random.default_rng(20)
    sk = random_chain(10, rng, along_y=True)
    goal = naive_fk(sk, random_pose(sk, 1000, rng).rotation[:, :9])[:, -1]
    start = random_pose(sk, 1000, rng)
    length = np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    rows = []
    for name, solve, its in (("ccd", ccd, 1000), ("fabrik", fabrik, 100), ("dls", dls, 100)):
        t0 = time.perf_counter()
        res = solve(sk, start, range(10), goal, max_iterations=its)
        dt = time.perf_counter() - t0
        assert res.reached_fraction >= 0.999, name
        assert np.all(res.error[res.reached] <= 1e-4 * length)
        np.testing.assert_allclose(naive_fk(sk, res.rotations_local), res.positions, atol=1e-9)
        rows.append(
            f"{name:7s} reached {res.reached_fraction:6.1%}  iterations mean "
            f"{res.iterations.mean():6.1f} max {res.iterations.max():4d}  "
            f"{dt * 1e6 / goal.shape[0]:7.1f} us/target"
        )
    print("\n" + "\n".join(rows))
