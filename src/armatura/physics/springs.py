"""Spring bones: secondary motion of hair, tails and accessories, after VRM's
``VRMC_springBone``; pure numpy, vectorized over chains.

A :class:`SpringChain` names a run of joints ``root .. tip`` (``tip`` a descendant of
``root``); each joint but the tip is a *head* whose child is its *tail*, and the head turns so
that its bone points at the simulated tail. Per link (a float for the chain, or one value per
link): ``stiffness`` (pull back to the animated direction), ``drag`` (0..1, the share of the
velocity lost per frame), ``gravity_power`` along ``gravity_dir``, and ``hit_radius`` (the
tail's ball). A :class:`Collider` is a sphere or a capsule on a joint. ``center`` names a joint
(the chain root or an ancestor) whose motion is taken out of the inertia: hair on a running
character sways with the head's turns, not with the run.

:func:`spring_rig` checks chains and colliders against a skeleton once (names, one chain per
joint, colliders outside the chains) and gives the :class:`SpringRig` that
:mod:`armatura.physics.springs_step` simulates. The update, the deviations from VRM's reference
and the guarantee that no tail ends inside a collider are written in docs/springs.md.
Conventions: docs/conventions.md (meters, seconds, +Y up, quaternions x, y, z, w).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import Float, as_float, positive
from armatura.errors import ValidationError
from armatura.math import transform
from armatura.skeleton.skeleton import Skeleton

__all__ = ["Collider", "SpringChain", "SpringRig", "collider_ends_model", "spring_rig"]

Int = NDArray[np.int32]


def _values(value: float | Sequence[float], name: str, low: float, high: float) -> Float:
    arr = as_float(value, name).reshape(-1)
    if arr.size == 0 or not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite numbers, got {value!r}")
    if np.any(arr < low) or np.any(arr > high):
        span = f"[{low:g}, {high:g}]" if np.isfinite(high) else f">= {low:g}"
        raise ValidationError(f"{name}: expected values {span}, got {value!r}")
    return arr


@dataclass(frozen=True, slots=True)
class SpringChain:
    """The joints ``root .. tip`` swung as a spring chain (see the module doc). Per-link
    settings are one number for every link or one per link (``tip`` has none);
    ``gravity_dir`` is one direction or one per link (normalized here). ``colliders`` are
    indices into the collider list given to :func:`spring_rig` (None: all of them)."""

    root: str
    tip: str
    stiffness: float | Sequence[float] = 1.0
    drag: float | Sequence[float] = 0.4
    gravity_power: float | Sequence[float] = 0.0
    gravity_dir: ArrayLike = (0.0, -1.0, 0.0)
    hit_radius: float | Sequence[float] = 0.02
    center: str | None = None
    colliders: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        for name in ("root", "tip"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ValidationError(f"{name}: expected a joint name, got {getattr(self, name)!r}")
        where = f"chain {self.root}:{self.tip}"
        set_ = object.__setattr__
        set_(self, "stiffness", _values(self.stiffness, f"{where}: stiffness", 0.0, np.inf))
        set_(self, "drag", _values(self.drag, f"{where}: drag", 0.0, 1.0))
        set_(
            self, "gravity_power", _values(self.gravity_power, f"{where}: gravity_power", 0, np.inf)
        )
        set_(self, "hit_radius", _values(self.hit_radius, f"{where}: hit_radius", 0.0, np.inf))
        g = as_float(self.gravity_dir, f"{where}: gravity_dir", (3,)).reshape(-1, 3)
        norm = np.linalg.norm(g, axis=-1)
        if not np.all(np.isfinite(g)) or np.any(norm == 0.0):
            raise ValidationError(f"{where}: gravity_dir: expected finite non-zero vectors")
        set_(self, "gravity_dir", g / norm[:, None])
        if self.colliders is not None:
            set_(self, "colliders", tuple(int(k) for k in self.colliders))


@dataclass(frozen=True, slots=True)
class Collider:
    """A sphere (``tail=None``) or a capsule from ``offset`` to ``tail`` (both in ``joint``'s
    frame) of ``radius`` meters."""

    joint: str
    radius: float
    offset: ArrayLike = (0.0, 0.0, 0.0)
    tail: ArrayLike | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.joint, str) or not self.joint:
            raise ValidationError(f"joint: expected a joint name, got {self.joint!r}")
        where = f"collider on {self.joint}"
        object.__setattr__(self, "radius", positive(self.radius, f"{where}: radius", zero=True))
        for name in ("offset", "tail"):
            value = getattr(self, name)
            if value is None:
                continue
            arr = as_float(value, f"{where}: {name}")
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise ValidationError(f"{where}: {name}: expected 3 finite numbers, got {value!r}")
            object.__setattr__(self, name, arr)


@dataclass(frozen=True, slots=True)
class SpringRig:
    """Chains and colliders bound to a skeleton (made by :func:`spring_rig`): ``L`` links,
    ``K`` colliders. Per link: ``head``/``tail`` joints, ``chain`` index, settings, ``center``
    joint (-1: model space); ``levels`` groups link indices by the head's depth (parents first),
    ``between`` the joints inside the chains' subtrees that lead to a head, by depth."""

    skeleton: Skeleton
    chains: tuple[SpringChain, ...]
    head: Int
    tail: Int
    chain: Int
    stiffness: Float
    drag: Float
    gravity: Float  # (L, 3): gravity_power * gravity_dir
    hit_radius: Float
    center: Int
    collider_joint: Int
    collider_ends: Float  # (K, 2, 3) in the joint's frame
    collider_radius: Float
    mask: NDArray[np.bool_]  # (L, K)
    levels: tuple[NDArray[np.intp], ...]
    between: tuple[Int, ...]

    @property
    def link_names(self) -> tuple[str, ...]:
        return tuple(self.skeleton.names[j] for j in self.head)


def _per_link(values: Float, links: int, name: str) -> Float:
    if values.shape[0] not in (1, links):
        raise ValidationError(
            f"{name}: expected one value or {links} (one per link), got {values.shape[0]}"
        )
    return np.broadcast_to(values, (links, *values.shape[1:]))


def spring_rig(
    skeleton: Skeleton, chains: Sequence[SpringChain], colliders: Sequence[Collider] = ()
) -> SpringRig:
    """Bind ``chains`` and ``colliders`` to ``skeleton``, checked (see the module doc)."""
    chains, colliders = tuple(chains), tuple(colliders)
    if not chains:
        raise ValidationError("chains: expected at least one spring chain, got none")
    head: list[int] = []
    tail: list[int] = []
    owner: dict[int, str] = {}
    settings: dict[str, list[Float]] = {k: [] for k in ("s", "d", "g", "h")}
    center: list[int] = []
    mask: list[NDArray[np.bool_]] = []
    chain_of: list[int] = []
    for c, ch in enumerate(chains):
        where = f"chain {ch.root}:{ch.tip}"
        try:
            joints = skeleton.chain(ch.root, ch.tip)
        except ValidationError as exc:
            raise ValidationError(f"{where}: {exc}") from None
        links = len(joints) - 1
        if links < 1:
            raise ValidationError(f"{where}: expected a tip below the root, got one joint")
        for j in joints[:-1]:
            if j in owner:
                raise ValidationError(
                    f"{where}: joint {skeleton.names[j]!r} is already in chain {owner[j]}"
                )
            owner[j] = f"{ch.root}:{ch.tip}"
        head += joints[:-1]
        tail += joints[1:]
        chain_of += [c] * links
        settings["s"].append(_per_link(ch.stiffness, links, f"{where}: stiffness"))  # type: ignore[arg-type]
        settings["d"].append(_per_link(ch.drag, links, f"{where}: drag"))  # type: ignore[arg-type]
        power = _per_link(ch.gravity_power, links, f"{where}: gravity_power")  # type: ignore[arg-type]
        direction = _per_link(ch.gravity_dir, links, f"{where}: gravity_dir")  # type: ignore[arg-type]
        settings["g"].append(power[:, None] * direction)
        settings["h"].append(_per_link(ch.hit_radius, links, f"{where}: hit_radius"))  # type: ignore[arg-type]
        centre = -1
        if ch.center is not None:
            centre = skeleton.index(ch.center)
            if centre != joints[0] and centre not in skeleton.ancestors(joints[0]):
                raise ValidationError(
                    f"{where}: center {ch.center!r} must be the chain's root or an ancestor"
                )
        center += [centre] * links
        row = np.ones(len(colliders), dtype=bool)
        if ch.colliders is not None:
            row[:] = False
            for k in ch.colliders:
                if not 0 <= k < len(colliders):
                    raise ValidationError(
                        f"{where}: collider {k} out of range for {len(colliders)} colliders"
                    )
                row[k] = True
        mask += [row] * links
    heads = np.asarray(head, dtype=np.int32)
    moved = np.zeros(len(skeleton), dtype=bool)
    for j in heads:
        moved[skeleton.subtree(int(j))] = True
    c_joint, c_ends, c_radius = [], [], []
    for col in colliders:
        j = skeleton.index(col.joint)
        if moved[j]:
            raise ValidationError(
                f"collider on {col.joint}: the joint is moved by a spring chain; expected a "
                "joint outside the chains"
            )
        c_joint.append(j)
        end = col.offset if col.tail is None else col.tail
        c_ends.append(np.stack([np.asarray(col.offset), np.asarray(end)]))
        c_radius.append(col.radius)
    lengths = np.linalg.norm(skeleton.rest.translation[np.asarray(tail)], axis=-1)
    if np.any(lengths == 0.0):
        i = int(np.flatnonzero(lengths == 0.0)[0])
        raise ValidationError(
            f"chain {chains[chain_of[i]].root}:{chains[chain_of[i]].tip}: joint "
            f"{skeleton.names[tail[i]]!r} sits on its parent; a link needs a length"
        )
    depth = skeleton.depths()
    # joints inside the chains' subtrees (not heads) on the way to a head: their frames are
    # recomputed from the turned heads above them before the heads below are simulated
    lead = np.zeros(len(skeleton), dtype=bool)
    for j in heads:
        lead[[a for a in skeleton.ancestors(int(j)) if moved[a]]] = True
    lead[heads] = False
    depths = np.unique(np.concatenate([depth[heads], depth[lead]]))
    levels = tuple(np.flatnonzero(depth[heads] == d) for d in depths)
    between = tuple(np.flatnonzero(lead & (depth == d)).astype(np.int32) for d in depths)
    return SpringRig(
        skeleton, chains, heads, np.asarray(tail, dtype=np.int32),
        np.asarray(chain_of, dtype=np.int32), np.concatenate(settings["s"]),
        np.concatenate(settings["d"]), np.concatenate(settings["g"]),
        np.concatenate(settings["h"]), np.asarray(center, dtype=np.int32),
        np.asarray(c_joint, dtype=np.int32), np.asarray(c_ends, dtype=np.float64).reshape(-1, 2, 3),
        np.asarray(c_radius, dtype=np.float64),
        np.asarray(mask, dtype=bool).reshape(len(head), len(colliders)), levels, between,
    )  # fmt: skip


def collider_ends_model(rig: SpringRig, model: Float) -> Float:
    """World ends ``(..., K, 2, 3)`` of the colliders from model matrices ``(..., J, 4, 4)``."""
    m = model[..., rig.collider_joint, None, :, :]
    return transform.transform_points(m, rig.collider_ends)
