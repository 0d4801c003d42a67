"""A ragdoll from any humanoid skeleton: :func:`ragdoll_from_skeleton`.

**Bodies.** The bone map (:func:`armatura.skeleton.bone_map.find_bone_map`) names the roles;
the hips are body 0. Every joint of the hips' subtree gets a body except three kinds, which
ride the body of their parent (keeping their start rotation):

- **zero-length** joints, which sit on their parent (CMU's ``LHipJoint``, ``LowerBack``,
  ``LeftShoulder``, ``lhand``): two joints at one point are one joint to a rigid body;
- **end sites**: leaves without a role (``Head_End``, ``LeftToeBase_End``);
- everything below a hand, the head and the toes (fingers, jaw, eyes, toe tips): bodies a few
  centimetres long would need a far shorter time step than the rest of the figure.

**Capsules.** A body's capsule runs through the points it must cover, in its frame: its
origin, the joints riding it and the origins of its child bodies. With one such point it is
the bone; with several, the line of their principal direction between the extreme points
(across the pelvis, across the shoulders). A leaf body (the built-in humanoid's hands, head and
toes) gets a capsule along its incoming bone, :data:`~armatura.physics.segments.LEAF_LENGTH`
long. Radii and masses: :mod:`armatura.physics.segments` (masses scaled to ``total_mass``).

**Joints.** From the IK limit presets (:mod:`armatura.ik.presets`), looked up by role
(``leftLowerArm`` -> ``elbow_l``, ``leftUpperLeg`` -> ``hip_l``, ...; a body without a role by
its name, else its nearest ancestor's), with their axes from the rest pose. A hinge or pivot
is one hinge with its range. A cone (ball, saddle, condyloid, plane) is up to three hinges
about ``ref``, ``axis x ref`` and the bone (the twist, for ball and saddle only), each limited
to the cone's extent along it: the box of the cone, as MuJoCo cannot limit a joint by an
ellipse or a polygon. When the middle range passes 80 degrees (the shoulders) the three hinges
would lock (gimbal lock at 90), so the joint is a ball limited by its largest angle instead.

**Contacts.** Excluded between a parent and a child, and between bodies whose capsules already
overlap in the rest pose (the thighs and the spine at the pelvis, the upper arms at the chest).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from armatura._checks import positive
from armatura.errors import ValidationError
from armatura.ik.limits import CONE_KINDS, JointLimit
from armatura.ik.presets import humanoid_limits, preset_key
from armatura.math import quat
from armatura.physics.ragdoll_spec import BodyJoint, RagdollSpec
from armatura.physics.segments import (
    LEAF_LENGTH,
    ROLE_RADIUS,
    ROLE_SEGMENT,
    SEGMENT_MASS,
    capsule_inertia,
    capsule_volume,
)
from armatura.skeleton import Skeleton, local_to_model
from armatura.skeleton.bone_map import BoneMap, find_bone_map

__all__ = ["ROLE_PRESET", "overlapping_pairs", "ragdoll_from_skeleton"]

ROLE_PRESET: Mapping[str, str] = {
    "spine": "spine", "chest": "chest", "upperChest": "chest", "neck": "neck", "head": "head",
    **{
        side + part: f"{key}_{side[0]}"
        for side in ("left", "right")
        for part, key in (
            ("Shoulder", "clavicle"), ("UpperArm", "shoulder"), ("LowerArm", "elbow"),
            ("Hand", "wrist"), ("UpperLeg", "hip"), ("LowerLeg", "knee"), ("Foot", "ankle"),
            ("Toes", "toes"),
        )
    },
}  # fmt: skip
"""The IK limit preset (:data:`armatura.ik.presets.HUMAN_LIMITS`) of each bone-map role."""

_ENDS = ("head", "leftHand", "rightHand", "leftToes", "rightToes")
_GIMBAL = np.radians(80.0)


def _role_part(role: str) -> str:
    for side in ("left", "right"):
        if role.startswith(side):
            return role[len(side)].lower() + role[len(side) + 1 :]
    return role


def _bodies(skeleton: Skeleton, roles: Mapping[int, str], root: int, height: float) -> list[int]:
    """The joints that get a body (module doc)."""
    ends = [j for j, r in roles.items() if r in _ENDS]
    if not any(roles.get(j) == "leftToes" for j in roles):
        ends += [j for j, r in roles.items() if r == "leftFoot"]
    if not any(roles.get(j) == "rightToes" for j in roles):
        ends += [j for j, r in roles.items() if r == "rightFoot"]
    below = {k for j in ends for k in skeleton.subtree(j) if k != j}
    out = []
    for j in skeleton.subtree(root):
        if j == root:
            out.append(j)
            continue
        short = np.linalg.norm(skeleton.rest.translation[j]) < 1e-4 * height
        leaf = skeleton.children(j).size == 0
        if j in below or (short and j not in ends) or (leaf and j not in roles):
            continue
        out.append(j)
    return out


def _inherited(skeleton: Skeleton, roles: Mapping[int, str], j: int) -> str:
    for k in [j, *skeleton.ancestors(j)]:
        if k in roles:
            return roles[k]
    return "hips"


def _capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Endpoints of the segment through ``points (N, 3)`` (the origin among them)."""
    if len(points) == 2:
        return points[0], points[1]
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean)
    axis = vt[0]
    s = (points - mean) @ axis
    return mean + s.min() * axis, mean + s.max() * axis


def _dofs(lim: JointLimit) -> tuple[BodyJoint, list[tuple[np.ndarray, float, float]], float]:
    """A preset limit as the joint MuJoCo can express (module doc)."""
    if lim.kind == "fixed":
        return "fixed", [], 0.0
    if lim.kind == "free":
        return "ball", [], float(np.pi)
    axis = np.asarray(lim.axis)
    if lim.kind not in CONE_KINDS:
        return "hinges", [(axis, lim.min_angle, lim.max_angle)], 0.0
    ref = np.asarray(lim.ref)
    perp = np.cross(axis, ref)
    if lim.polygon is not None:
        poly = np.asarray(lim.polygon)
        (a_lo, b_lo), (a_hi, b_hi) = poly.min(axis=0), poly.max(axis=0)
    else:
        a_lo, a_hi, b_lo, b_hi = -lim.swing[0], lim.swing[0], -lim.swing[1], lim.swing[1]
    twist = lim.kind in ("ball", "saddle")
    if max(-b_lo, b_hi) > _GIMBAL:
        extents = [-a_lo, a_hi, -b_lo, b_hi, *((-lim.min_angle, lim.max_angle) if twist else ())]
        return "ball", [], float(min(np.pi, max(extents)))
    hinges = [(ref, float(a_lo), float(a_hi)), (perp, float(b_lo), float(b_hi))]
    if twist:
        hinges.append((axis, lim.min_angle, lim.max_angle))
    return "hinges", hinges, 0.0


def overlapping_pairs(
    frames: np.ndarray, capsule: np.ndarray, radius: np.ndarray
) -> set[tuple[int, int]]:
    """Body pairs ``(a, b)``, ``a < b``, whose capsules intersect when the bodies stand at
    ``frames (B, 4, 4)`` (the capsule axes sampled at 33 points each)."""
    t = np.linspace(0.0, 1.0, 33)[:, None]
    ends = np.einsum("bij,bkj->bki", frames[:, :3, :3], capsule) + frames[:, None, :3, 3]
    points = ends[:, :1] + t[None] * (ends[:, 1:] - ends[:, :1])  # (B, 33, 3)
    out = set()
    for a in range(len(frames)):
        gap = np.linalg.norm(points[a][None, :, None] - points[a + 1 :, None], axis=-1)
        near = gap.min(axis=(1, 2)) < radius[a] + radius[a + 1 :]
        out |= {(a, a + 1 + int(k)) for k in np.flatnonzero(near)}
    return out


def ragdoll_from_skeleton(
    skeleton: Skeleton,
    *,
    total_mass: float = 75.0,
    bone_map: BoneMap | None = None,
    fixed_root: bool = False,
    radii: Mapping[str, float] | None = None,
) -> RagdollSpec:
    """The ragdoll of a humanoid ``skeleton`` (module doc): ``total_mass`` kg split by de Leva's
    table; ``bone_map`` when the roles are known (default: found by name and topology; a
    skeleton the bone map cannot read is a ValidationError naming the missing roles);
    ``fixed_root`` hangs the hips from the world instead of a free joint; ``radii`` (joint
    name -> meters) replaces the table's radius of the bodies riding those joints (as
    :func:`armatura.physics.fit.fitted_radii` measures them on a skinned mesh)."""
    total_mass = positive(total_mass, "total_mass")
    radii = dict(radii or {})
    for name, value in radii.items():
        if name not in skeleton.names:
            raise ValidationError(f"radii: no joint {name!r} in the skeleton")
        positive(value, f"radii[{name!r}]")
    if bone_map is None:
        try:
            bone_map = find_bone_map(skeleton)
        except ValidationError as exc:
            raise ValidationError(
                f"ragdoll: cannot rig this skeleton as a humanoid: {exc}"
            ) from None
    roles = {j: r for r, j in bone_map.roles.items()}
    root = bone_map["hips"]
    model = local_to_model(skeleton)
    height = float(np.ptp(model[:, 1, 3]))
    if height <= 0:
        raise ValidationError("skeleton: the rest pose has no height along +Y to size a ragdoll")
    joints = _bodies(skeleton, roles, root, height)
    index = {j: b for b, j in enumerate(joints)}
    parent = [-1] + [0] * (len(joints) - 1)
    riders: dict[int, list[int]] = {b: [] for b in range(len(joints))}
    body_of: dict[int, int] = {}
    for j in skeleton.subtree(root):
        if j in index:
            body_of[j] = index[j]
            if j != root:
                parent[index[j]] = body_of[int(skeleton.parents[j])]
                riders[parent[index[j]]].append(j)
        else:
            body_of[j] = body_of[int(skeleton.parents[j])]
            riders[body_of[j]].append(j)
    inverse = np.linalg.inv(model)
    count = len(joints)
    capsule = np.zeros((count, 2, 3))
    radius = np.zeros(count)
    role_of = [_inherited(skeleton, roles, j) for j in joints]
    for b, j in enumerate(joints):
        radius[b] = radii.get(skeleton.names[j], ROLE_RADIUS[role_of[b]] * height)
        pts = [(inverse[j] @ model[k])[:3, 3] for k in riders[b]]
        pts = [p for p in pts if np.linalg.norm(p) > 1e-4 * height]
        if pts:
            capsule[b] = _capsule(np.array([np.zeros(3), *pts]))
            continue
        incoming = quat.rotate(quat.conjugate(skeleton.rest.rotation[j]),
                               skeleton.rest.translation[j])  # fmt: skip
        size = float(np.linalg.norm(incoming))
        part = _role_part(role_of[b])
        length = LEAF_LENGTH[part] * height if part in LEAF_LENGTH else 0.5 * size
        capsule[b, 1] = incoming / max(size, 1e-12) * length
    axis = capsule[:, 1] - capsule[:, 0]
    length = np.linalg.norm(axis, axis=-1)
    volume = capsule_volume(radius, length)
    segment = [ROLE_SEGMENT[r] for r in role_of]
    mass = np.zeros(count)
    for name, share in SEGMENT_MASS.items():
        members = [b for b in range(count) if segment[b] == name]
        sides = 2 if name not in ("head", "lower_trunk", "trunk") else 1
        if not members:
            mass[0] += share * sides * total_mass
            continue
        weight = volume[members] / volume[members].sum()
        mass[members] += share * sides * total_mass * weight
    inertia = capsule_inertia(mass, radius, length)
    z = np.broadcast_to([0.0, 0.0, 1.0], (count, 3))
    direction = np.where(length[:, None] > 1e-9, axis / np.maximum(length, 1e-12)[:, None], z)
    rotation = quat.from_two_vectors(z, direction)
    names = {skeleton.names[j]: ROLE_PRESET[r] for j, r in roles.items() if r in ROLE_PRESET}
    for j in joints[1:]:
        p = int(skeleton.parents[j])
        if skeleton.names[j] not in names and preset_key(skeleton.names[j], skeleton.names[p]):
            continue  # humanoid_limits finds it by name
        if skeleton.names[j] not in names:
            names[skeleton.names[j]] = ROLE_PRESET.get(_inherited(skeleton, roles, j), "spine")
    limits = humanoid_limits(skeleton, names=names)
    kinds: list[BodyJoint] = ["fixed" if fixed_root else "free"]
    hinge_body: list[int] = []
    hinge_axis: list[np.ndarray] = []
    hinge_range: list[tuple[float, float]] = []
    ball = np.zeros(count)
    for b, j in enumerate(joints[1:], start=1):
        kind, hinges, angle = _dofs(limits[j])
        ball[b] = angle
        kinds.append(kind)
        for ax, lo, hi in hinges:
            hinge_body.append(b)
            hinge_axis.append(ax)
            hinge_range.append((lo, hi))
    exclude = {(parent[b], b) for b in range(1, count)}
    exclude |= overlapping_pairs(model[joints], capsule, radius)
    return RagdollSpec(
        skeleton=skeleton,
        body_joint=np.array(joints),
        body_parent=np.array(parent),
        joint_type=tuple(kinds),
        capsule=capsule,
        radius=radius,
        mass=mass,
        com=capsule.mean(axis=1),
        inertia=inertia,
        inertia_rotation=rotation,
        hinge_body=np.array(hinge_body, dtype=np.int32),
        hinge_axis=np.array(hinge_axis).reshape(-1, 3),
        hinge_range=np.array(hinge_range).reshape(-1, 2),
        ball_range=ball,
        exclude=np.array(sorted(exclude), dtype=np.int32).reshape(-1, 2),
    )
