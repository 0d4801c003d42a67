"""Shared helpers of the IK solver tests: random chains and poses, a reference FK (a naive
loop with scipy's Rotation, independent of armatura's FK), limits of every kind, brute force."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from armatura.ik.limits import JointLimit, Limits
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton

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


def straight() -> Skeleton:
    return Skeleton.from_offsets(
        list("abcd"), [-1, 0, 1, 2], [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0, 1, 0]]
    )


def circle(frames: int, radius: float = 1.5, height: float = 1.5) -> np.ndarray:
    a = np.linspace(0.0, 2 * np.pi, frames, endpoint=False)
    return np.stack([radius * np.cos(a), np.full(frames, height), radius * np.sin(a)], axis=-1)


def y_tree() -> Skeleton:
    """A spine splitting into two arms at the chest (a sub-base), plus a neck off the tree."""
    names = ["root", "spine", "chest", "l1", "l2", "l3", "r1", "r2", "r3", "neck"]
    parents = [-1, 0, 1, 2, 3, 4, 2, 6, 7, 2]
    offsets = [[0, 0, 0], [0, 1, 0], [0, 1, 0], [0.3, 0.2, 0], [1, 0, 0], [1, 0, 0]]
    offsets += [[-0.3, 0.2, 0], [-1, 0, 0], [-1, 0, 0], [0, 0.5, 0]]
    return Skeleton.from_offsets(names, parents, offsets)
