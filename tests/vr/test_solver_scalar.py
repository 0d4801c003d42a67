"""The plain-float kernels of one live avatar against the batch path and the reference
quaternions: the two-bone chain per frame of a random batch (the batch path solves all the
frames at once), and the products and rotations of :mod:`armatura.math.quat`."""

from __future__ import annotations

import numpy as np

from armatura.math import quat
from armatura.vr import solver_scalar
from armatura.vr.solver_limbs import chain_ik, chain_ik_batch


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_products_and_rotations_are_the_references() -> None:
    rng = np.random.default_rng(3)
    a, b, v = _unit(rng, 200), _unit(rng, 200), rng.normal(size=(200, 3))
    for k in range(200):
        got = solver_scalar.multiply(tuple(a[k]), tuple(b[k]))  # type: ignore[arg-type]
        np.testing.assert_allclose(got, quat.multiply(a[k], b[k]), atol=1e-15)
        got_v = solver_scalar.rotate(tuple(a[k]), tuple(v[k]))  # type: ignore[arg-type]
        np.testing.assert_allclose(got_v, quat.rotate(a[k], v[k]), atol=1e-14)
        m = quat.as_matrix(a[k])
        np.testing.assert_allclose(solver_scalar.from_matrix(m.tolist()),
                                   quat.from_matrix(m), atol=1e-14)  # fmt: skip


def test_one_chain_equals_the_batch_solve() -> None:
    rng = np.random.default_rng(11)
    n = 400
    parent_rot = _unit(rng, n)
    parent_pos = rng.normal(size=(n, 3))
    offsets = np.array([[0.1, 0.0, 0.02], [0.0, -0.3, 0.0], [0.0, -0.28, 0.01]])
    rotations = _unit(rng, 3)
    # targets inside, at and beyond the reach (0.58 m) of the root
    root = parent_pos + quat.rotate(parent_rot, offsets[0])
    target = root + rng.normal(size=(n, 3)) * rng.uniform(0.1, 0.45, size=(n, 1))
    pole = root + rng.normal(size=(n, 3))
    for soft, tol in ((0.0, None), (0.05, 1e-4)):
        batch = chain_ik_batch(parent_rot, parent_pos, offsets, rotations, target, pole, tol,
                               soft)  # fmt: skip
        scalar = 0
        for k in range(n):
            args = (parent_rot[k : k + 1], parent_pos[k : k + 1], offsets, rotations,
                    target[k : k + 1], pole[k : k + 1])  # fmt: skip
            one = solver_scalar.chain_ik_one(
                *(tuple(x[0].tolist()) for x in (args[0], args[1])),  # type: ignore[arg-type]
                offsets.tolist(), rotations.tolist(), tuple(target[k]), tuple(pole[k]),  # type: ignore[arg-type]
                tol, soft,
            )  # fmt: skip
            scalar += one is not None
            got = chain_ik(*args, tolerance=tol, soft=soft)
            np.testing.assert_allclose(got.rotations_local[0], batch.rotations_local[k],
                                       atol=1e-12)  # fmt: skip
            assert got.reached[0] == batch.reached[k]
        assert scalar == n  # no degenerate chain among these: all took the float path
        assert 0 < batch.reached.sum() < n  # some reach, some fall short


def test_a_degenerate_chain_falls_back_to_the_batch_path() -> None:
    offsets = np.array([[0.0, 0.0, 0.0], [0.0, -0.3, 0.0], [0.0, -0.3, 0.0]])
    rotations = np.tile([0.0, 0.0, 0.0, 1.0], (3, 1))
    parent = (np.array([[0.0, 0.0, 0.0, 1.0]]), np.zeros((1, 3)))
    target, pole = np.array([[0.0, -0.5, 0.0]]), np.array([[0.0, -2.0, 0.0]])  # pole on axis
    assert solver_scalar.chain_ik_one((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), offsets.tolist(),
                                      rotations.tolist(), (0.0, -0.5, 0.0),
                                      (0.0, -2.0, 0.0)) is None  # fmt: skip
    got = chain_ik(*parent, offsets, rotations, target, pole)
    want = chain_ik_batch(*parent, offsets, rotations, target, pole)
    np.testing.assert_array_equal(got.rotations_local, want.rotations_local)
