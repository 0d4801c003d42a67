"""FABRIK: random reachable targets, limits, named degenerate cases, smooth paths.

Reference FK is a naive loop with scipy's Rotation, independent of armatura's FK.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from armatura.errors import ValidationError
from armatura.ik.fabrik import fabrik
from armatura.ik.fabrik_tree import fabrik_tree
from armatura.ik.limits import JointLimit, Limits, violation
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model

KINDS = ("fixed", "pivot", "hinge", "saddle", "condyloid", "ball", "plane", "free")


def random_chain(n: int, rng: np.random.Generator, *, along_y: bool = False) -> Skeleton:
    """``n`` joints of random bone lengths, in random directions or straight along +Y (the
    harder case: random poses then put many targets near full extension)."""
    dirs = np.tile([0.0, 1.0, 0.0], (n, 1)) if along_y else rng.normal(size=(n, 3))
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    offsets = dirs * rng.uniform(0.3, 1.5, (n, 1))
    offsets[0] = rng.normal(size=3)
    return Skeleton.from_offsets([f"j{i}" for i in range(n)], np.arange(n) - 1, offsets)


def random_pose(
    skeleton: Skeleton, batch: int, rng: np.random.Generator, spread: float = 1.2
) -> Pose:
    n = len(skeleton)
    rv = rng.normal(size=(batch, n, 3))
    rv *= rng.uniform(0, spread, (batch, n, 1)) / np.linalg.norm(rv, axis=-1, keepdims=True)
    t = np.broadcast_to(skeleton.rest.translation, (batch, n, 3)).copy()
    return Pose(t, quat.from_rotvec(rv), np.ones((batch, n, 3)))


def naive_fk(skeleton: Skeleton, rotations: np.ndarray) -> np.ndarray:
    """Chain positions ``(B, n, 3)`` from local rotations ``(B, n - 1, 4)`` (scipy)."""
    t = skeleton.rest.translation
    b, m = rotations.shape[:2]
    acc = Rotation.identity(b)
    out = [np.broadcast_to(t[0], (b, 3))]
    for k in range(m):
        acc = acc * Rotation.from_quat(rotations[:, k])
        out.append(out[-1] + acc.apply(t[k + 1]))
    return np.stack(out, axis=1)


def limits_for(n: int) -> Limits:
    """One limit of every kind along the chain (bone axis +Y in the rest-local frame)."""
    out: list[JointLimit | None] = []
    for i in range(n - 1):
        kind = KINDS[i % len(KINDS)]
        if kind == "hinge":
            out.append(JointLimit("hinge", axis=(1, 0, 0), min_angle=-0.3, max_angle=1.5))
        elif kind == "pivot":
            out.append(JointLimit("pivot", axis=(0, 1, 0), min_angle=-0.5, max_angle=0.5))
        elif kind in ("fixed", "free"):
            out.append(JointLimit(kind))
        else:
            out.append(
                JointLimit(
                    kind,
                    axis=(0, 1, 0),
                    min_angle=-0.4,
                    max_angle=0.4,
                    swing=(0.8, 0.5),
                    ref=(1, 0, 0),
                )
            )
    return Limits.from_joints(out)


def check_lengths(skeleton: Skeleton, result: object) -> None:
    rot = result.rotations_local  # type: ignore[attr-defined]
    pos = naive_fk(skeleton, rot.reshape(-1, *rot.shape[-2:]))
    expect = result.positions  # type: ignore[attr-defined]
    np.testing.assert_allclose(pos, expect.reshape(-1, *expect.shape[-2:]), atol=1e-9)
    want = np.linalg.norm(skeleton.rest.translation[1:], axis=-1)
    got = np.linalg.norm(np.diff(pos, axis=1), axis=-1)
    np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=1e-9)


def test_fabrik_reaches_random_targets() -> None:
    rng = np.random.default_rng(1)
    sk = random_chain(10, rng, along_y=True)
    goal = naive_fk(sk, random_pose(sk, 2000, rng).rotation[:, :9])[:, -1]
    res = fabrik(sk, random_pose(sk, 2000, rng), range(10), goal)
    length = np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    assert np.mean(res.error <= 1e-4 * length) >= 0.999
    assert res.reached_fraction >= 0.999
    check_lengths(sk, res)
    np.testing.assert_allclose(
        res.positions[:, 0], np.tile(sk.rest.translation[0], (2000, 1)), atol=1e-12
    )


def test_fabrik_limits_never_violated() -> None:
    rng = np.random.default_rng(2)
    sk = random_chain(9, rng)
    lim = limits_for(9)
    goal = naive_fk(sk, random_pose(sk, 500, rng).rotation[:, :8])[:, -1]
    res = fabrik(sk, random_pose(sk, 500, rng), range(9), goal, limits=lim)
    assert violation(res.rotations_local, lim, rest=sk.rest.rotation[:8]).max() <= 1e-9
    check_lengths(sk, res)
    np.testing.assert_array_equal(
        res.reached, res.error <= 1e-4 * np.linalg.norm(sk.rest.translation[1:], axis=-1).sum()
    )


def hinge_chain() -> tuple[Skeleton, Limits]:
    sk = Skeleton.from_offsets(["a", "b", "c"], [-1, 0, 1], [[0, 0, 0], [0, 1, 0], [0, 0.8, 0]])
    lim = JointLimit("hinge", axis=(1, 0, 0), min_angle=-0.2, max_angle=0.9)
    return sk, Limits.from_joints([lim, lim])


def brute_force_hinge(sk: Skeleton, lim: Limits, goal: np.ndarray) -> float:
    """Smallest effector distance over a fine grid of the two hinge angles."""
    a = np.linspace(-0.2, 0.9, 1101)
    t1, t2 = np.meshgrid(a, a, indexing="ij")
    l1, l2 = 1.0, 0.8  # rotations about +X take +Y toward +Z
    y = l1 * np.cos(t1) + l2 * np.cos(t1 + t2)
    z = l1 * np.sin(t1) + l2 * np.sin(t1 + t2)
    return float(np.sqrt((y - goal[1]) ** 2 + (z - goal[2]) ** 2 + goal[0] ** 2).min())


@pytest.mark.parametrize("goal", [[0.0, -1.0, 0.5], [0.0, 0.5, -1.2], [0.4, 1.0, 1.0]])
def test_fabrik_hinge_excludes_target_closest_feasible(goal: list[float]) -> None:
    sk, lim = hinge_chain()
    res = fabrik(sk, sk.rest, [0, 1, 2], goal, limits=lim, max_iterations=300)
    assert not res.reached
    assert res.error <= brute_force_hinge(sk, lim, np.array(goal)) + 2e-3
    assert violation(res.rotations_local, lim).max() <= 1e-9


def straight() -> Skeleton:
    return Skeleton.from_offsets(
        list("abcd"), [-1, 0, 1, 2], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]]
    )


def test_fabrik_target_at_root() -> None:
    sk = straight()
    res = fabrik(sk, sk.rest, [0, 1, 2, 3], [0.0, 0.0, 0.0])
    assert res.reached and np.all(np.isfinite(res.rotations_local))
    check_lengths(sk, res)


def test_fabrik_zero_length_bone() -> None:
    sk = Skeleton.from_offsets(list("abc"), [-1, 0, 1], [[0, 0, 0], [0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValidationError, match="non-zero length"):
        fabrik(sk, sk.rest, [0, 1, 2], [0.0, 0.5, 0.5])


@pytest.mark.parametrize("goal", [[0.0, 1.5, 0.0], [0.0, -2.0, 0.0], [1.0, 1.0, 0.5]])
def test_fabrik_collinear_chain(goal: list[float]) -> None:
    sk = straight()
    res = fabrik(sk, sk.rest, [0, 1, 2, 3], goal)
    assert res.reached
    check_lengths(sk, res)


def test_fabrik_nan_target() -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="target"):
        fabrik(sk, sk.rest, [0, 1, 2, 3], [0.0, np.nan, 0.0])


def test_fabrik_unreachable_stretches_toward_target() -> None:
    sk = straight()
    goal = np.array([[4.0, 3.0, 0.0], [0.0, 0.0, -9.0]])
    res = fabrik(sk, sk.rest, [0, 1, 2, 3], goal)
    assert not res.reached.any()
    unit = goal / np.linalg.norm(goal, axis=-1, keepdims=True)
    np.testing.assert_allclose(res.positions[:, -1], 3.0 * unit, atol=1e-9)
    np.testing.assert_allclose(res.error, np.linalg.norm(goal, axis=-1) - 3.0, atol=1e-9)


def circle(frames: int, radius: float = 1.5, height: float = 1.5) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, frames, endpoint=False)
    return np.stack([radius * np.cos(a), np.full(frames, height), radius * np.sin(a)], axis=-1)


def test_fabrik_smooth_circle_path() -> None:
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
        res = fabrik(
            sk, pose, range(6), goal, initial=None if previous is None else previous.positions
        )
        assert res.reached
        if previous is not None:
            change = quat.angle_between(previous.rotations_local, res.rotations_local)
            assert change.max() < 10 * step, f"frame {k}: {change.max()}"
            assert np.all(quat.dot(previous.rotations_local, res.rotations_local) > 0)
        rot = pose.rotation.copy()
        rot[:5] = res.rotations_local
        pose = Pose(pose.translation, rot, pose.scale)
        previous = res


def test_fabrik_broadcasts_pose_and_targets() -> None:
    rng = np.random.default_rng(4)
    sk = random_chain(4, rng)
    pose = random_pose(sk, 3, rng)
    goal = rng.normal(size=(5, 1, 3))
    res = fabrik(sk, pose, ["j0", "j1", "j2", "j3"], goal)
    assert res.rotations_local.shape == (5, 3, 3, 4)
    assert res.positions.shape == (5, 3, 4, 3)
    assert res.iterations.shape == (5, 3)


def test_fabrik_bad_arguments() -> None:
    sk = straight()
    with pytest.raises(ValidationError, match="child"):
        fabrik(sk, sk.rest, [0, 2, 3], [0, 1, 0])
    with pytest.raises(ValidationError, match="initial"):
        fabrik(sk, sk.rest, [0, 1, 2, 3], [0, 1, 0], initial=np.zeros((3, 3)))
    with pytest.raises(ValidationError, match="limits"):
        fabrik(sk, sk.rest, [0, 1, 2, 3], [0, 1, 0], limits=Limits.from_joints([None]))


def y_tree() -> Skeleton:
    """A spine splitting into two arms at the chest (a sub-base), plus a neck off the tree."""
    names = ["root", "spine", "chest", "l1", "l2", "l3", "r1", "r2", "r3", "neck"]
    parents = [-1, 0, 1, 2, 3, 4, 2, 6, 7, 2]
    offsets = [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0.3, 0.2, 0], [1, 0, 0], [1, 0, 0]]
    offsets += [[-0.3, 0.2, 0], [-1, 0, 0], [-1, 0, 0], [0, 0.5, 0]]
    return Skeleton.from_offsets(names, parents, offsets)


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
