"""RagdollSpec: a ragdoll as plain arrays, engine-agnostic (no simulator is imported here).

A ragdoll is a tree of rigid **bodies**, each riding one joint of a skeleton (``body_joint``,
increasing, so parents come first: ``body_parent[b] < b``). Body 0 rides the root joint of the
simulation (the hips); it has a ``free`` joint (or ``fixed`` when the ragdoll hangs from the
world, as a pendulum does). Every other body turns against its parent by its joint:

- ``hinges``: one to three hinges applied in order (``R(a_1, q_1) R(a_2, q_2) R(a_3, q_3)``,
  each axis in the joint's rest-local frame, i.e. intrinsic angles), each limited to its
  ``hinge_range``; a cone limit becomes the box of its ranges about ``ref``, ``axis x ref`` and
  the bone (twist), in that order;
- ``ball``: a 3-dof joint whose total rotation angle from rest is at most ``ball_range``
  (radians; MuJoCo can limit nothing else of a ball joint);
- ``fixed``: welded at rest.

The joint acts on the delta from the rest rotation, ``local = rest * delta``, as the IK limits
do (:mod:`armatura.ik.limits`). Geometry, in the body's frame (the joint's frame: the frame its
children's offsets are written in): one capsule from ``capsule[b, 0]`` to ``capsule[b, 1]``
with ``radius[b]`` (a sphere when both ends meet); ``mass[b]`` (kg) at ``com[b]``, principal
moments ``inertia[b]`` (kg m^2) about axes turned by ``inertia_rotation[b]`` (x, y, z, w).
``exclude`` lists body pairs that never collide. Joints of the skeleton that carry no body
ride the body of their nearest ancestor that has one (``body_of``), keeping their start
rotation; joints outside the simulated subtree (above or beside the root body) keep theirs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from armatura._checks import Float, as_float
from armatura.errors import ValidationError
from armatura.skeleton import Skeleton

__all__ = ["BODY_JOINTS", "BodyJoint", "RagdollSpec"]

BodyJoint = Literal["free", "fixed", "hinges", "ball"]
BODY_JOINTS: tuple[str, ...] = ("free", "fixed", "hinges", "ball")


def _ints(x: object, name: str, shape: tuple[int, ...]) -> NDArray[np.int32]:
    arr = np.asarray(x)
    if arr.size == 0:
        arr = arr.reshape(shape).astype(np.int32)
    if arr.shape != shape or not np.issubdtype(arr.dtype, np.integer):
        raise ValidationError(f"{name}: expected integers of shape {shape}, got {arr.shape}")
    out = arr.astype(np.int32)
    out.setflags(write=False)
    return out


def _floats(x: object, name: str, shape: tuple[int, ...]) -> Float:
    arr = as_float(x, name)  # type: ignore[arg-type]
    if arr.shape != shape:
        raise ValidationError(f"{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValidationError(f"{name}: expected finite numbers, got NaN or inf")
    arr = arr.copy()
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class RagdollSpec:
    """The bodies, joints and collision rules of a ragdoll on ``skeleton`` (module doc).

    ``B`` bodies, ``H`` hinges, ``E`` excluded pairs. An instance that exists is valid."""

    skeleton: Skeleton
    body_joint: NDArray[np.int32]
    body_parent: NDArray[np.int32]
    joint_type: tuple[BodyJoint, ...]
    capsule: Float
    radius: Float
    mass: Float
    com: Float
    inertia: Float
    inertia_rotation: Float
    hinge_body: NDArray[np.int32]
    hinge_axis: Float
    hinge_range: Float
    ball_range: Float
    exclude: NDArray[np.int32]

    def __post_init__(self) -> None:
        if not isinstance(self.skeleton, Skeleton):
            raise ValidationError(
                f"skeleton: expected a Skeleton, got {type(self.skeleton).__name__}"
            )
        joint = np.asarray(self.body_joint)
        count = int(joint.size)
        if count < 1:
            raise ValidationError("body_joint: expected at least one body, got none")
        joint = _ints(joint, "body_joint", (count,))
        if np.any(np.diff(joint) <= 0) or joint[0] < 0 or joint[-1] >= len(self.skeleton):
            raise ValidationError(
                "body_joint: expected increasing joint indices of the skeleton, got "
                f"{joint.tolist()}"
            )
        parent = _ints(self.body_parent, "body_parent", (count,))
        if parent[0] != -1 or np.any(parent[1:] < 0) or np.any(parent >= np.arange(count)):
            raise ValidationError(
                "body_parent: expected -1 for body 0 and a lower body index for every other, "
                f"got {parent.tolist()}"
            )
        for b in range(1, count):
            if int(joint[parent[b]]) not in self.skeleton.ancestors(int(joint[b])):
                raise ValidationError(
                    f"body_parent: body {b} ({self.skeleton.names[joint[b]]!r}) hangs from "
                    f"body {parent[b]}, whose joint is not one of its ancestors"
                )
        kinds = tuple(self.joint_type)
        if len(kinds) != count or any(k not in BODY_JOINTS for k in kinds):
            raise ValidationError(f"joint_type: expected {count} of {BODY_JOINTS}, got {kinds!r}")
        if kinds[0] not in ("free", "fixed") or any(k == "free" for k in kinds[1:]):
            raise ValidationError(
                "joint_type: expected 'free' or 'fixed' for body 0 and no other 'free' body"
            )
        capsule = _floats(self.capsule, "capsule", (count, 2, 3))
        radius = _floats(self.radius, "radius", (count,))
        mass = _floats(self.mass, "mass", (count,))
        if np.any(radius <= 0) or np.any(mass <= 0):
            raise ValidationError("radius, mass: expected positive values for every body")
        com = _floats(self.com, "com", (count, 3))
        inertia = _floats(self.inertia, "inertia", (count, 3))
        if np.any(inertia <= 0):
            raise ValidationError("inertia: expected positive principal moments")
        rot = _floats(self.inertia_rotation, "inertia_rotation", (count, 4))
        rot = rot / np.linalg.norm(rot, axis=-1, keepdims=True)
        hinges = int(np.asarray(self.hinge_body).size)
        hinge_body = _ints(self.hinge_body, "hinge_body", (hinges,))
        axis = _floats(self.hinge_axis, "hinge_axis", (hinges, 3))
        axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
        ranges = _floats(self.hinge_range, "hinge_range", (hinges, 2))
        if np.any(ranges[:, 0] > ranges[:, 1]) or np.any(np.abs(ranges) > np.pi + 1e-9):
            raise ValidationError("hinge_range: expected lo <= hi within [-pi, pi] per hinge")
        if np.any(np.diff(hinge_body) < 0):
            raise ValidationError("hinge_body: expected the hinges grouped by body, in order")
        per_body = np.bincount(hinge_body, minlength=count) if hinges else np.zeros(count, int)
        for b, k in enumerate(kinds):
            if (k == "hinges") != (per_body[b] > 0) or per_body[b] > 3:
                raise ValidationError(
                    f"hinge_body: body {b} is {k!r} with {per_body[b]} hinges; expected 1 to 3 "
                    "hinges for 'hinges' and none otherwise"
                )
        ball = np.asarray(self.ball_range, dtype=np.float64)
        if ball.shape != (count,):
            raise ValidationError(f"ball_range: expected shape ({count},), got {ball.shape}")
        for b, k in enumerate(kinds):
            if k == "ball" and not 0 < ball[b] <= np.pi + 1e-9:
                raise ValidationError(f"ball_range: body {b} needs an angle in (0, pi]")
        ball = ball.copy()
        ball.setflags(write=False)
        pairs = int(np.asarray(self.exclude).size // 2)
        exclude = _ints(np.asarray(self.exclude).reshape(-1, 2), "exclude", (pairs, 2))
        if pairs and (exclude.min() < 0 or exclude.max() >= count):
            raise ValidationError(f"exclude: expected body indices in 0..{count - 1}")
        for name, value in (
            ("body_joint", joint), ("body_parent", parent), ("joint_type", kinds),
            ("capsule", capsule), ("radius", radius), ("mass", mass), ("com", com),
            ("inertia", inertia), ("inertia_rotation", rot), ("hinge_body", hinge_body),
            ("hinge_axis", axis), ("hinge_range", ranges), ("ball_range", ball),
            ("exclude", exclude),
        ):  # fmt: skip
            object.__setattr__(self, name, value)

    @property
    def body_count(self) -> int:
        return int(self.body_joint.size)

    @property
    def root_joint(self) -> int:
        """The skeleton joint body 0 rides."""
        return int(self.body_joint[0])

    @property
    def body_names(self) -> tuple[str, ...]:
        return tuple(self.skeleton.names[j] for j in self.body_joint)

    @property
    def total_mass(self) -> float:
        return float(self.mass.sum())

    def body_of(self) -> NDArray[np.int32]:
        """The body each skeleton joint rides (-1: outside the simulated subtree)."""
        out = np.full(len(self.skeleton), -1, dtype=np.int32)
        index = {int(j): b for b, j in enumerate(self.body_joint)}
        for j in self.skeleton.subtree(self.root_joint):
            p = int(self.skeleton.parents[j])
            out[j] = index[j] if j in index else out[p]
        return out

    def hinges_of(self, body: int) -> NDArray[np.intp]:
        """Indices of ``body``'s hinges, in the order they apply."""
        return np.flatnonzero(self.hinge_body == body)
