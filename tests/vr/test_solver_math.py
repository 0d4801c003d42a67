"""The solver's lean quaternion kernels against :mod:`armatura.math.quat` (the reference):
the same bits, one matrix at a time (each Shepperd case alone) and in mixed batches."""

from __future__ import annotations

import numpy as np

from armatura.math import quat
from armatura.vr import solver_math


def test_from_matrix_is_the_references_bit_for_bit() -> None:
    rng = np.random.default_rng(7)
    q = rng.normal(size=(4000, 4))
    q[:40, 3] = 0.0  # half turns: w = 0, the sign tie
    q[40:80, :3] *= 1e-6  # near identity: the trace case
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    m = quat.as_matrix(q)
    for k in range(0, 4000, 7):  # one avatar a frame: each case alone
        np.testing.assert_array_equal(solver_math.from_matrix(m[k : k + 1]),
                                      quat.from_matrix(m[k : k + 1]))  # fmt: skip
    np.testing.assert_array_equal(solver_math.from_matrix(m), quat.from_matrix(m))  # mixed
    back = quat.as_matrix(solver_math.from_matrix(m))
    np.testing.assert_allclose(back, m, atol=1e-12)
