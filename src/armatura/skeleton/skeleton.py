"""The joint hierarchy: names, a parents array in depth-first order, and the rest pose."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura.errors import ValidationError
from armatura.skeleton.pose import Pose

__all__ = ["Skeleton", "check_parents"]


def check_parents(parents: ArrayLike, names: tuple[str, ...] | None = None) -> NDArray[np.int32]:
    """``parents`` as int32, checked: roots are -1, ``parents[j] < j``, depth-first order.

    Depth-first means every subtree is a contiguous run of indices: the parent of joint ``j``
    is ``j - 1`` or one of the ancestors of ``j - 1``.
    """
    arr = np.asarray(parents)
    if arr.ndim != 1 or (arr.size and not np.issubdtype(arr.dtype, np.integer)):
        raise ValidationError(f"parents: expected a 1-D integer array, got {arr.dtype} {arr.shape}")
    arr = arr.astype(np.int32)

    def label(j: int) -> str:
        return f"joint {j} {names[j]!r}" if names is not None else f"joint {j}"

    bad = np.flatnonzero((arr >= np.arange(arr.size)) | (arr < -1))
    if bad.size:
        j = int(bad[0])
        raise ValidationError(
            f"parents: {label(j)} has parent {int(arr[j])}, expected -1 or an index < {j} "
            "(parents[j] < j; use armatura.skeleton.build to reorder a tree)"
        )
    # depth-first: walk the ancestor stack of the previous joint
    stack: list[int] = []
    for j in range(arr.size):
        p = int(arr[j])
        while stack and stack[-1] != p:
            stack.pop()
        if p >= 0 and not stack:
            raise ValidationError(
                f"parents: {label(j)} has parent {p}, whose subtree already ended; expected "
                "depth-first order (use armatura.skeleton.build to reorder a tree)"
            )
        stack.append(j)
    return arr


@dataclass(frozen=True, slots=True)
class Skeleton:
    """Joint names, ``parents`` (int32, -1 for roots, ``parents[j] < j``, depth-first) and the
    rest pose (local TRS of shape ``(J, .)``). An instance that exists is valid."""

    names: tuple[str, ...]
    parents: NDArray[np.int32]
    rest: Pose

    def __post_init__(self) -> None:
        names = tuple(self.names)
        for j, n in enumerate(names):
            if not isinstance(n, str) or not n:
                raise ValidationError(f"names: joint {j} needs a non-empty string name, got {n!r}")
        seen: dict[str, int] = {}
        for j, n in enumerate(names):
            if n in seen:
                raise ValidationError(f"names: {n!r} appears twice (joints {seen[n]} and {j})")
            seen[n] = j
        parents = check_parents(self.parents, names)
        if parents.size != len(names):
            raise ValidationError(
                f"parents: expected {len(names)} entries (one per name), got {parents.size}"
            )
        if not isinstance(self.rest, Pose) or self.rest.shape != ():
            raise ValidationError("rest: expected a Pose of shape (J, .) with no batch axes")
        if self.rest.joint_count != len(names):
            raise ValidationError(
                f"rest: expected {len(names)} joints, got {self.rest.joint_count}"
            )
        parents.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", parents)

    @classmethod
    def from_offsets(
        cls, names: tuple[str, ...] | list[str], parents: ArrayLike, offsets: ArrayLike
    ) -> Skeleton:
        """A skeleton whose rest pose is pure translation ``offsets (J, 3)``."""
        return cls(tuple(names), np.asarray(parents), Pose.from_arrays(offsets))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def joint_count(self) -> int:
        return len(self.names)

    @property
    def roots(self) -> NDArray[np.intp]:
        return np.flatnonzero(self.parents < 0)

    def index(self, name: str) -> int:
        """Index of the joint called ``name``."""
        try:
            return self.names.index(name)
        except ValueError:
            near = ", ".join(self.names[:8]) + (", ..." if len(self.names) > 8 else "")
            raise ValidationError(f"joint {name!r} not found; joints are: {near}") from None

    def resolve(self, joint: int | str) -> int:
        """Joint index from a name or an index (negative indices count from the end)."""
        if isinstance(joint, str):
            return self.index(joint)
        j = int(joint)
        if not -len(self) <= j < len(self):
            raise ValidationError(f"joint: index {j} out of range for {len(self)} joints")
        return j % len(self)

    def children(self, joint: int | str) -> NDArray[np.intp]:
        """Direct children of ``joint``."""
        return np.flatnonzero(self.parents == self.resolve(joint))

    def subtree(self, joint: int | str) -> range:
        """``joint`` and all its descendants: a contiguous index range (depth-first order)."""
        j = self.resolve(joint)
        end = j + 1
        depth = self.depths()
        while end < len(self) and depth[end] > depth[j]:
            end += 1
        return range(j, end)

    def ancestors(self, joint: int | str) -> list[int]:
        """``joint``'s parent, grandparent, ... up to its root."""
        out: list[int] = []
        p = int(self.parents[self.resolve(joint)])
        while p >= 0:
            out.append(p)
            p = int(self.parents[p])
        return out

    def chain(self, start: int | str, end: int | str) -> list[int]:
        """Joint indices from ``start`` down to its descendant ``end``, both included."""
        s, e = self.resolve(start), self.resolve(end)
        path = [e, *self.ancestors(e)]
        if s not in path:
            raise ValidationError(
                f"chain: {self.names[e]!r} is not a descendant of {self.names[s]!r}"
            )
        return path[: path.index(s) + 1][::-1]

    def depths(self) -> NDArray[np.int32]:
        """Number of ancestors of every joint (roots have depth 0)."""
        depth = np.zeros(len(self), dtype=np.int32)
        for j in range(len(self)):
            p = self.parents[j]
            if p >= 0:
                depth[j] = depth[p] + 1
        return depth

    def bone_lengths(self) -> NDArray[np.float64]:
        """Rest-pose distance from each joint's parent to the joint in model space (roots: 0)."""
        from armatura.skeleton.fk import local_to_model

        pos = local_to_model(self, self.rest)[..., :3, 3]
        parent_pos = pos[np.maximum(self.parents, 0)]
        return np.where(self.parents >= 0, np.linalg.norm(pos - parent_pos, axis=-1), 0.0)
