"""Build a :class:`Skeleton` from any tree, reordering it depth-first."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from armatura.errors import ValidationError
from armatura.skeleton.pose import Pose
from armatura.skeleton.skeleton import Skeleton

__all__ = ["build", "depth_first_order"]


def depth_first_order(parents: Sequence[int]) -> NDArray[np.intp]:
    """A permutation listing the tree ``parents`` (any order, -1 for roots) depth-first.

    Siblings keep their original relative order. Cycles and out-of-range parents are errors.
    """
    n = len(parents)
    par = [int(p) for p in parents]
    children: list[list[int]] = [[] for _ in range(n)]
    roots: list[int] = []
    for j, p in enumerate(par):
        if p == -1:
            roots.append(j)
        elif 0 <= p < n and p != j:
            children[p].append(j)
        else:
            raise ValidationError(f"parents: joint {j} has parent {p}, expected -1 or 0..{n - 1}")
    order: list[int] = []
    stack = roots[::-1]
    while stack:
        j = stack.pop()
        order.append(j)
        stack.extend(children[j][::-1])
    if len(order) != n:
        missing = sorted(set(range(n)) - set(order))
        raise ValidationError(f"parents: joints {missing[:5]} are in a cycle (no path to a root)")
    return np.asarray(order, dtype=np.intp)


def build(
    names: Sequence[str],
    parents: Sequence[int] | Sequence[str | None],
    rest: Pose | None = None,
) -> tuple[Skeleton, NDArray[np.intp]]:
    """A valid skeleton from a tree in any order.

    ``parents`` holds parent indices (-1 for roots) or parent names (None for roots).
    Returns the skeleton and ``order``: ``skeleton.names[k] == names[order[k]]``, so per-joint
    arrays of the input reorder as ``array[..., order, :]``.
    """
    names = [str(n) for n in names]
    if len(parents) != len(names):
        raise ValidationError(f"parents: expected {len(names)} entries, got {len(parents)}")
    lookup = {n: j for j, n in enumerate(names)}
    idx: list[int] = []
    for j, p in enumerate(parents):
        if p is None:
            idx.append(-1)
        elif isinstance(p, str):
            if p not in lookup:
                raise ValidationError(f"parents: joint {names[j]!r} names unknown parent {p!r}")
            idx.append(lookup[p])
        else:
            idx.append(int(p))
    order = depth_first_order(idx)
    inverse = np.empty_like(order)
    inverse[order] = np.arange(order.size)
    new_parents = np.array([-1 if idx[o] < 0 else inverse[idx[o]] for o in order], dtype=np.int32)
    rest = Pose.identity(len(names)) if rest is None else rest
    if rest.shape != () or rest.joint_count != len(names):
        raise ValidationError(f"rest: expected a Pose of {len(names)} joints and no batch axes")
    skeleton = Skeleton(tuple(names[o] for o in order), new_parents, rest[order])
    return skeleton, order
