"""armatura.app.ik_bench: the setup every solver shares, the ikpy chain's equivalence, the rows."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from armatura.app import ik_bench as ikbench
from armatura.errors import UnsupportedError, ValidationError
from armatura.math import euler, quat
from armatura.skeleton import local_to_model


def test_setup_chain_and_targets() -> None:
    problem = ikbench.setup(joints=10, targets=200, seed=3)
    assert problem.joints == 10
    assert problem.chain == tuple(range(10))
    assert problem.skeleton.parents.tolist() == [-1, *range(9)]
    assert problem.length == pytest.approx(1.0)
    assert problem.tolerance == pytest.approx(1e-4)
    assert problem.targets.shape == (200, 3)
    # reachable: never farther from the root than the chain is long
    assert np.all(np.linalg.norm(problem.targets, axis=-1) <= problem.length + 1e-12)
    # the rest pose is bent (not the singular straight line)
    tip = local_to_model(problem.skeleton)[-1, :3, 3]
    assert np.linalg.norm(tip) < problem.length - 1e-3


def test_setup_is_seeded() -> None:
    a = ikbench.setup(targets=50, seed=1).targets
    np.testing.assert_array_equal(a, ikbench.setup(targets=50, seed=1).targets)
    assert not np.allclose(a, ikbench.setup(targets=50, seed=2).targets)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"joints": 1}, "joints: expected an integer >= 2"),
        ({"targets": 0}, "targets: expected an integer >= 1"),
        ({"seed": -1}, "seed: expected an integer >= 0"),
        ({"joints": 2.5}, "joints: expected an integer"),
    ],
)
def test_setup_rejects(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        ikbench.setup(**kwargs)  # type: ignore[arg-type]


def test_run_solver_rejects_unknown_solver() -> None:
    with pytest.raises(ValidationError, match="solver: expected one of fabrik, ccd, dls"):
        ikbench.run_solver(ikbench.setup(targets=2), "jacobian")


def test_end_effector_error_of_known_solution_is_zero() -> None:
    """Rotations that generated a target put the end effector on it."""
    problem = ikbench.setup(joints=5, targets=1)
    rng = np.random.default_rng(0)
    q = quat.normalize(rng.normal(size=(3, 4, 4)))
    pose = problem.skeleton.rest.broadcast_to((3,))
    rotation = pose.rotation.copy()
    rotation[:, :-1] = q
    tips = local_to_model(problem.skeleton, type(pose)(pose.translation, rotation, pose.scale))
    error = ikbench.end_effector_error(problem, q, tips[:, -1, :3, 3])
    np.testing.assert_allclose(error, 0.0, atol=1e-15)


def test_ikpy_chain_is_the_same_chain() -> None:
    """ikpy's own forward kinematics of its chain agrees with ours for the same rotations."""
    pytest.importorskip("ikpy")
    problem = ikbench.setup(joints=6, targets=1)
    chain = ikbench.ikpy_chain(problem)
    assert len(chain.links) == 1 + 3 * 5 + 1
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = quat.normalize(rng.normal(size=(1, 5, 4)))
        angles = np.zeros(len(chain.links))
        angles[1:-1] = euler.as_euler(q[0], "xyz").ravel()
        theirs = np.asarray(chain.forward_kinematics(angles))[:3, 3]
        ours = ikbench.end_effector_error(problem, q, theirs[None])
        assert ours[0] < 1e-12
        back = ikbench.ikpy_rotations(angles[None])
        np.testing.assert_allclose(np.abs(np.sum(back * q, axis=-1)), 1.0, atol=1e-12)


def test_compare_rows_are_sane() -> None:
    pytest.importorskip("ikpy")
    comparison = ikbench.compare(joints=5, targets=30, seed=0, ikpy=True, ikpy_targets=6)
    doc = comparison.as_json()
    assert doc["joints"] == 5 and doc["targets"] == 30
    assert [r["solver"] for r in doc["results"]] == ["fabrik", "ccd", "dls", "ikpy"]
    for row in doc["results"]:
        assert 0.0 <= row["reached_fraction"] <= 1.0
        assert math.isfinite(row["max_error"]) and row["max_error"] >= 0.0
        assert 0 <= row["median_iterations"] <= ikbench.MAX_ITERATIONS + 1
        assert row["us_per_solve"] > 0.0
    fabrik = comparison.row("fabrik")
    assert fabrik is not None and fabrik.targets == 30 and fabrik.reached_fraction >= 0.9
    peer = comparison.row("ikpy")
    assert peer is not None and peer.targets == 6
    assert "first 6 of 30" in doc["results"][-1]["note"]
    assert peer.reached_fraction >= 0.5


def test_compare_without_ikpy_row() -> None:
    comparison = ikbench.compare(joints=3, targets=5, ikpy=False, repeats=1)
    assert [r.solver for r in comparison.rows] == ["fabrik", "ccd", "dls"]
    assert all("note" not in r for r in comparison.as_json()["results"])


def test_ikpy_missing_is_an_error_naming_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("ikpy", "ikpy.chain", "ikpy.link"):
        monkeypatch.setitem(sys.modules, name, None)  # makes `import ikpy` raise ImportError
    with pytest.raises(UnsupportedError, match=r"pip install 'armatura\[bench\]'"):
        ikbench.compare(joints=3, targets=2, ikpy=True, repeats=1)


def test_ikpy_missing_leaves_the_row_out_by_default(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ikbench, "ikpy_available", lambda: False)
    comparison = ikbench.compare(joints=3, targets=2, repeats=1)
    assert comparison.row("ikpy") is None
