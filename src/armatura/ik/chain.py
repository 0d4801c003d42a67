"""What the iterative solvers share: the joints they move, as flat arrays, and the way back.

A :class:`Linkage` is a set of joints of a skeleton (a chain, or the union of several chains)
taken out of a pose and flattened over the batch: local rotations ``(N, K, 4)``, the vector from
each joint's parent to the joint in the parent's rotated frame ``offsets (N, K, 3)`` and, for a
joint whose parent is not in the set, its fixed model position and parent model rotation. Its
forward kinematics (:func:`forward`) is :func:`armatura.skeleton.fk.chain_to_model`: a loop over
the K joints, vectorized over N.

Bone vectors are measured on the given pose (model space), so translations and scales of the
pose are honoured as long as the scales above a solved joint are uniform. See
``docs/conventions.md`` for the quaternion and array conventions.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float, broadcast
from armatura.errors import ValidationError
from armatura.ik import _small
from armatura.ik.limits import JointLimit, Limits, project
from armatura.ik.result import IKResult
from armatura.math import quat
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.fk import chain_to_model, model_rotations

__all__ = [
    "Linkage",
    "aim",
    "forward",
    "linkage",
    "resolve_chain",
    "rotation_between",
    "targets",
]

Joint = int | str


def resolve_chain(skeleton: Skeleton, chain: Sequence[Joint]) -> NDArray[np.intp]:
    """Joint indices of ``chain`` (root to effector), checked: each joint's parent is the one
    before it, at least two joints."""
    if isinstance(chain, str) or not isinstance(chain, Sequence):
        raise ValidationError(
            f"chain: expected a sequence of joint indices or names, got {type(chain).__name__}"
        )
    n = len(skeleton)
    joints = np.array(
        [j if type(j) is int and 0 <= j < n else skeleton.resolve(j) for j in chain],
        dtype=np.intp,
    )
    if joints.size < 2:
        raise ValidationError(f"chain: expected at least 2 joints, got {joints.size}")
    if not (skeleton.parents[joints[1:]] != joints[:-1]).any():
        return joints
    for a, b in pairwise(joints):
        if skeleton.parents[b] != a:
            raise ValidationError(
                f"chain: expected {skeleton.names[b]!r} to be a child of {skeleton.names[a]!r}, "
                f"its parent is {int(skeleton.parents[b])} (use skeleton.chain(start, end))"
            )
    return joints


def targets(target: ArrayLike, name: str = "target") -> Float:
    """``target (..., 3)`` as finite float64; ValidationError naming ``name`` otherwise."""
    t = as_float(target, name, (3,))
    if not np.all(np.isfinite(t)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    return t


@dataclass(frozen=True, slots=True)
class Linkage:
    """Joints ``joints (K,)`` (increasing skeleton indices) flattened over a batch of N.

    ``parent[k]`` indexes ``joints`` (-1: the joint's parent is outside the set, and its model
    position ``anchor_position[:, k]`` and parent model rotation ``anchor_rotation[:, k]`` are
    fixed); ``solved`` indexes ``joints`` too. ``batch`` is the caller's batch shape.
    """

    joints: NDArray[np.intp]
    parent: NDArray[np.intp]
    solved: NDArray[np.intp]
    local: Float
    offsets: Float
    anchor_position: Float
    anchor_rotation: Float
    batch: tuple[int, ...]

    @property
    def lengths(self) -> Float:
        """``(N, K)`` distance from each joint's parent (0 for anchored joints)."""
        return np.sqrt(np.einsum("nki,nki->nk", self.offsets, self.offsets))

    def total_length(self) -> Float:
        """``(N,)`` sum of the bone lengths: the chain length."""
        return self.lengths.sum(axis=-1)


def _closure(skeleton: Skeleton, joints: set[int]) -> list[int]:
    """``joints`` plus every joint between one of them and its nearest ancestor in the set."""
    out = set(joints)
    for j in joints:
        path: list[int] = []
        for a in skeleton.ancestors(j):
            if a in joints:
                out.update(path)
                break
            path.append(a)
    return sorted(out)


def linkage(
    skeleton: Skeleton,
    pose: Pose,
    joints: Sequence[int],
    solved: Sequence[int],
    batch: tuple[int, ...],
) -> Linkage:
    """Take ``joints`` (skeleton indices; their closure is added) out of ``pose``.

    ``solved`` are the skeleton indices whose rotations the solver changes; ``batch`` the
    broadcast batch shape of the pose and the targets. Zero-length bones (a joint at its
    parent's position) are a ValidationError: no rotation of the parent can move them.
    """
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    if pose.joint_count != len(skeleton):
        raise ValidationError(
            f"pose: expected {len(skeleton)} joints (the skeleton's), got {pose.joint_count}"
        )
    broadcast("pose and target", np.empty(pose.shape), np.empty(batch))
    ks = _closure(skeleton, set(joints))
    index = {j: k for k, j in enumerate(ks)}
    parent = np.array([index.get(int(skeleton.parents[j]), -1) for j in ks], dtype=np.intp)
    model_pos = local_to_model(skeleton, pose)[..., :3, 3]
    rot = pose.rotation
    model_rot = model_rotations(skeleton, rot)  # scale-free
    n = int(np.prod(batch, dtype=np.int64))
    kk = len(ks)

    def flat(a: Float, trailing: int) -> Float:
        return np.broadcast_to(a, (*batch, kk, trailing)).reshape(n, kk, trailing).copy()

    sel = np.array(ks, dtype=np.intp)
    parents = skeleton.parents[sel].astype(np.intp)
    has_parent = parents >= 0
    par = np.maximum(parents, 0)
    parent_rot = np.where(has_parent[:, None], model_rot[..., par, :], quat.identity())
    bone = model_pos[..., sel, :] - model_pos[..., par, :]
    offsets = np.where((parent >= 0)[:, None], quat.rotate(quat.conjugate(parent_rot), bone), 0.0)
    lengths = np.linalg.norm(offsets, axis=-1).reshape(-1, len(ks))
    zero = (parent >= 0) & np.any(lengths <= 1e-12 * max(float(lengths.max()), 1e-300), axis=0)
    if np.any(zero):
        j = ks[int(np.flatnonzero(zero)[0])]
        raise ValidationError(
            f"chain: expected bones of non-zero length, got joint {skeleton.names[j]!r} at the "
            f"position of its parent {skeleton.names[int(skeleton.parents[j])]!r}"
        )
    solved_k = np.array(sorted(index[j] for j in solved), dtype=np.intp)
    return Linkage(
        joints=sel,
        parent=parent,
        solved=solved_k,
        local=flat(rot[..., sel, :], 4),
        offsets=flat(offsets, 3),
        anchor_position=flat(model_pos[..., sel, :], 3),
        anchor_rotation=flat(parent_rot, 4),
        batch=batch,
    )


def forward(link: Linkage, local: Float) -> tuple[Float, Float]:
    """Model rotations ``(N, K, 4)`` and positions ``(N, K, 3)`` of ``local (N, K, 4)``.

    ``local`` may cover a subset of the batch as long as the linkage arrays were indexed alike
    (use :func:`take`).
    """
    return chain_to_model(
        link.parent,
        local,
        link.offsets,
        root_rotation=link.anchor_rotation,
        root_position=link.anchor_position,
    )


def take(link: Linkage, rows: NDArray[np.intp]) -> Linkage:
    """The linkage restricted to batch rows ``rows`` (the still-active elements)."""
    return Linkage(
        link.joints,
        link.parent,
        link.solved,
        link.local[rows],
        link.offsets[rows],
        link.anchor_position[rows],
        link.anchor_rotation[rows],
        link.batch,
    )


def rotation_between(u: Float, v: Float) -> Float:
    """Shortest-arc rotations taking ``u`` to ``v`` (``(N, 3)``); identity where either is ~0."""
    nu = np.einsum("...i,...i->...", u, u)
    nv = np.einsum("...i,...i->...", v, v)
    bad = (nu <= 1e-300) | (nv <= 1e-300)
    if np.any(bad):
        u = np.where(bad[..., None], 1.0, u)
        v = np.where(bad[..., None], 1.0, v)
        return np.where(bad[..., None], quat.identity(), quat.from_two_vectors(u, v))
    return quat.from_two_vectors(u, v)


def aim(local: Float, offset: Float, direction: Float) -> Float:
    """``local`` changed by a swing only so that ``rotate(result, offset)`` points along
    ``direction`` (both in the parent's frame): ``from_two_vectors(local * offset, d) * local``.

    The twist about the bone is the one ``local`` had; a zero ``direction`` keeps ``local``.
    The result keeps the hemisphere of ``local`` (``dot >= 0``).
    """
    out = quat.multiply(rotation_between(quat.rotate(local, offset), direction), local)
    sign = np.where(np.einsum("...i,...i->...", out, local) < 0, -1.0, 1.0)
    return out * sign[..., None]


def as_batch(
    values: ArrayLike, name: str, batch: tuple[int, ...], trailing: tuple[int, ...]
) -> Float:
    """``values`` broadcast to ``(*batch, *trailing)`` and flattened to ``(N, *trailing)``."""
    arr = as_float(values, name, trailing)
    try:
        out = np.broadcast_to(arr, (*batch, *trailing))
    except ValueError:
        raise ValidationError(
            f"{name}: expected a shape broadcastable to {(*batch, *trailing)}, got {arr.shape}"
        ) from None
    return out.reshape(-1, *trailing).copy()


@dataclass(frozen=True, slots=True)
class Problem:
    """A validated solve: the linkage, targets ``(N, G, 3)``, tolerance ``(N,)``, limits."""

    link: Linkage
    target: Float
    tolerance: Float
    constraint: Constraint


def prepare(
    skeleton: Skeleton,
    pose: Pose,
    joints: Sequence[int],
    solved: Sequence[int],
    target: ArrayLike,
    goals: int | None,
    limits: Limits | None,
    tolerance: float | None,
    max_iterations: int,
) -> Problem:
    """Validate the common arguments and flatten everything over the broadcast batch.

    ``goals`` is None for one target ``(..., 3)``, else the number of targets ``(..., G, 3)``.
    """
    t = targets(target)
    if goals is not None and (t.ndim < 2 or t.shape[-2] != goals):
        raise ValidationError(f"targets: expected shape (..., {goals}, 3), got {t.shape}")
    if not isinstance(pose, Pose):
        raise ValidationError(f"pose: expected a Pose, got {type(pose).__name__}")
    if (
        isinstance(max_iterations, bool)
        or int(max_iterations) != max_iterations
        or max_iterations < 0
    ):
        raise ValidationError(f"max_iterations: expected an integer >= 0, got {max_iterations!r}")
    tb = t.shape[:-1] if goals is None else t.shape[:-2]
    batch = broadcast("pose and target", np.empty(pose.shape), np.empty(tb))
    link = linkage(skeleton, pose, joints, solved, batch)
    g = 1 if goals is None else goals
    flat_t = np.broadcast_to(t.reshape(*tb, g, 3), (*batch, g, 3)).reshape(-1, g, 3).copy()
    if tolerance is None:
        tol = 1e-4 * link.total_length()
    else:
        if not np.isfinite(tolerance) or tolerance <= 0:
            raise ValidationError(f"tolerance: expected a positive number, got {tolerance!r}")
        tol = np.full(flat_t.shape[0], float(tolerance))
    rest = skeleton.rest.rotation[link.joints[link.solved]]
    return Problem(link, flat_t, tol, Constraint(limits, skeleton, link.joints[link.solved], rest))


def prepare_chains(
    skeleton: Skeleton,
    pose: Pose,
    chains: Sequence[NDArray[np.intp]],
    target: ArrayLike,
    goals: int | None,
    limits: Limits | None,
    tolerance: float | None,
    max_iterations: int,
) -> Problem:
    """:func:`prepare` for chains resolved by :func:`resolve_chain` (root to effector): every
    chain joint is involved, every one but the chains' own effectors solved (increasing
    skeleton order). ``goals`` as for :func:`prepare` (None: one chain, one target)."""
    joints = sorted({int(j) for c in chains for j in c})
    solved = sorted({int(j) for c in chains for j in c[:-1]})
    return prepare(skeleton, pose, joints, solved, target, goals, limits, tolerance, max_iterations)


class Constraint:
    """The joint limits of the solved joints (``None``: no limits), applied to local rotations.

    ``limits`` has one entry per solved joint (in the solver's order) or one per skeleton
    joint. ``one(s, q)`` projects the rotations ``q (N, 4)`` of solved joint ``s`` (an index
    into the solved joints); ``all(q)`` projects ``(N, S, 4)``.
    """

    def __init__(
        self,
        limits: Limits | None,
        skeleton: Skeleton,
        solved: NDArray[np.intp],
        rest: Float,
    ) -> None:
        self.active = False
        self.rest = rest
        self.kinds: list[str] = ["free"] * len(solved)
        self.axes: list[Float | None] = [None] * len(solved)
        self._all: Limits | None = None
        self._one: list[Limits | None] = [None] * len(solved)
        if limits is None:
            return
        if not isinstance(limits, Limits):
            raise ValidationError(f"limits: expected a Limits, got {type(limits).__name__}")
        joints = list(limits.joints)
        if len(joints) == len(skeleton):
            joints = [joints[int(j)] for j in solved]
        elif len(joints) != len(solved):
            raise ValidationError(
                f"limits: expected {len(solved)} entries (one per solved joint) or "
                f"{len(skeleton)} (one per skeleton joint), got {len(joints)}"
            )
        self._all = Limits.from_joints(joints)
        for s, lim in enumerate(joints):
            if isinstance(lim, JointLimit) and lim.kind != "free":
                self._one[s] = Limits.from_joints([lim])
                self.kinds[s] = lim.kind
                self.active = True
                self.axes[s] = np.asarray(lim.axis, dtype=np.float64)

    def hinge_axis(self, s: int) -> Float | None:
        """The hinge axis of solved joint ``s`` in its parent's frame (``rest * axis``)."""
        axis = self.axes[s]
        if self.kinds[s] != "hinge" or axis is None:
            return None
        return quat.rotate(self.rest[s], axis)

    def aim(self, s: int, local: Float, offset: Float, direction: Float) -> Float:
        """:func:`aim` then :meth:`one`; a hinge aims at ``direction`` flattened into its
        plane, which makes the result the closest bone direction the hinge allows."""
        axis = self.hinge_axis(s)
        if axis is not None:
            direction = direction - np.einsum("...i,i->...", direction, axis)[..., None] * axis
        return self.one(s, aim(local, offset, direction))

    def one(self, s: int, q: Float) -> Float:
        lim = self._one[s]
        if lim is None:
            return q
        return project(q[:, None], lim, rest=self.rest[s : s + 1])[:, 0]

    def all(self, q: Float) -> Float:
        if self._all is None:
            return q
        return project(q, self._all, rest=self.rest)


def goal_error(
    problem: Problem,
    positions: Float,
    effectors: NDArray[np.intp],
    rows: NDArray[np.intp] | slice = slice(None),
) -> Float:
    """Largest distance ``(n,)`` from the effectors (indices into the linkage) to their targets."""
    d = positions[:, effectors] - problem.target[rows]
    return np.sqrt(np.einsum("ngi,ngi->ng", d, d)).max(axis=-1)


def result(
    problem: Problem, local: Float, positions: Float, error: Float, iterations: NDArray[np.int32]
) -> IKResult:
    """The :class:`IKResult` of a solve, reshaped to the caller's batch."""
    link = problem.link
    b = link.batch
    rot = local[:, link.solved]
    rot = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
    return IKResult(
        rotations_local=rot.reshape(*b, link.solved.size, 4),
        positions=positions.reshape(*b, positions.shape[1], 3),
        reached=(error <= problem.tolerance).reshape(b),
        error=error.reshape(b),
        iterations=iterations.reshape(b),
    )


def single(
    skeleton: Skeleton,
    pose: Pose,
    joints: NDArray[np.intp],
    target: ArrayLike,
    limits: Limits | None,
    tolerance: float | None,
    max_iterations: int,
) -> tuple[_small.Chain, _small.Vec, float] | None:
    """The fast path's problem for one pose and one target without limits: the chain in
    Python floats, the goal and the tolerance; None where the batched path must run (a batch,
    limits, non-unit scales, or bad arguments: the batched path raises those errors)."""
    if limits is not None or not isinstance(pose, Pose) or pose.translation.ndim != 2:
        return None
    if pose.joint_count != len(skeleton):
        return None
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, int | np.integer):
        return None
    if max_iterations < 0:
        return None
    if isinstance(target, np.ndarray) and target.dtype == np.float64 and target.shape == (3,):
        t = target
    else:
        try:
            t = np.asarray(target, dtype=np.float64)
        except (TypeError, ValueError):
            return None
        if t.shape != (3,):
            return None
    gx, gy, gz = t.tolist()
    if not (math.isfinite(gx) and math.isfinite(gy) and math.isfinite(gz)):
        return None
    goal = (gx, gy, gz)
    if tolerance is not None and (not np.isfinite(tolerance) or tolerance <= 0):
        return None
    chain = _small.take_chain(skeleton, pose, [int(j) for j in joints])
    if chain is None:
        return None
    tol = 1e-4 * chain.total if tolerance is None else float(tolerance)
    return chain, goal, tol
