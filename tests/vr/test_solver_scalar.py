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


class _Stateless:
    """A :class:`~armatura.vr.solver.Clock` with no memory: every frame of a batch stands
    alone, so the batch solve of N frames equals N solves of one frame each."""

    def __init__(self, feet: tuple[np.ndarray, np.ndarray]) -> None:
        self._feet = feet

    def lowpass(self, key: str, values: np.ndarray, time_constant: float) -> np.ndarray:
        return values

    def unwrap(self, angle: np.ndarray) -> np.ndarray:
        return angle

    def hands(self, side: int, goal: tuple, chest_pos: np.ndarray, chest_delta: np.ndarray):  # type: ignore[no-untyped-def, type-arg]
        return goal

    def feet(self, pelvis: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = pelvis.shape[0]
        return self._feet[0][:n], self._feet[1][:n]


def test_one_frame_joint_pass_equals_the_batch_pass() -> None:
    """The whole per-frame solve (:func:`~armatura.vr.solver.solve_frames`) of a real walk's
    trace, hands pushed out of reach, the head lowered and feet under and far from the hips
    (the shrug's reach steps, the trunk's twist and crouch lean, the fold, the soft legs),
    all frames at once (NumPy batch pass) against each frame
    alone (the plain-float pass)."""
    import warnings

    from armatura.anim import sample
    from armatura.app.units import CMU_TO_METERS
    from armatura.io import bvh
    from armatura.skeleton import local_to_model
    from armatura.vr.simulate import DeviceOffsets, trace_from_motion
    from armatura.vr.solver import SolverParams, devices, prepare, solve_frames
    from assets import TEST_DATA

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        data = bvh.read(TEST_DATA / "bvh" / "cmu_131_01_start_walk_stop.bvh",
                        scale=CMU_TO_METERS)  # fmt: skip
    times = np.arange(0, 600, 5) / 120.0
    world = local_to_model(data.skeleton, sample(data.clip, data.skeleton, times))
    trace = trace_from_motion(data.skeleton, world, times, offsets=DeviceOffsets())
    setup = prepare(data.skeleton, None, DeviceOffsets(), SolverParams())
    rng = np.random.default_rng(5)
    n = len(times)
    pos = trace.positions.copy()
    pos[:, 1:] += rng.normal(size=(n, 2, 3)) * 0.25  # some hands far out of reach
    pos[::3, 0, 1] -= rng.uniform(0.2, 1.0, size=len(pos[::3]))  # crouches: the trunk leans
    head = pos[:, 0]
    ankles = head[:, None, :] + rng.normal(size=(n, 2, 3)) * 0.3
    ankles[..., 1] = head[:, None, 1] - rng.uniform(0.3, 1.8, size=(n, 2))
    forwards = rng.normal(size=(n, 2, 3))
    forwards[..., 1] = 0.0
    forwards /= np.linalg.norm(forwards, axis=-1, keepdims=True)
    valid = np.ones((n, 3), dtype=bool)
    dev_rot, dev_pos = devices(setup, pos, trace.rotations)
    batch = solve_frames(setup, _Stateless((ankles, forwards)), dev_rot, dev_pos, valid,
                         dev_rot[:, 0], dev_pos[:, 0])  # fmt: skip
    for k in range(n):
        one = solve_frames(setup, _Stateless((ankles[k : k + 1], forwards[k : k + 1])),
                           dev_rot[k : k + 1], dev_pos[k : k + 1], valid[k : k + 1],
                           dev_rot[k : k + 1, 0], dev_pos[k : k + 1, 0])  # fmt: skip
        np.testing.assert_allclose(one[0][0], batch[0][k], atol=1e-10)
        np.testing.assert_array_equal(one[2][0], batch[2][k])
    assert 0 < batch[2].sum() < 2 * n  # some hands reached, some not
