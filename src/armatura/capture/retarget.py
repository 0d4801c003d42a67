"""Retargeting: one skeleton's motion on another's, across proportions, rest poses and axes.

Both skeletons' humanoid roles come from their bone maps
(:func:`armatura.skeleton.bone_map.find_bone_map`). :func:`retarget_map` measures the two rest
poses once; :func:`retarget` then moves any batch of source poses onto the target.

**Rotations, relative to each rest pose in model space.** For a role joint with source model
rotation ``R_s`` (rest ``R_s0``) and target rest model rotation ``Q_t0``, the target's model
rotation is ``Q_t = (R_s R_s0^-1) A Q_t0``: the change the source joint made from its rest
pose, applied after the *alignment* ``A``, the rotation that lays the target's rest bone
along the source's. A bone is the vector from a role joint to the next role along its chain
(hips -> spine -> chest -> upper chest -> neck -> head; shoulder -> upper arm -> lower arm
-> hand; upper leg -> lower leg -> foot -> toes), skipping roles at the same place (CMU's
``lowerback`` sits on its ``Hips``). ``A`` is the shortest arc from the target's bone, turned
by the facing ``G``, to the source's, times ``G``; a role with no next role (head, hands,
toes) takes its parent role's ``A``. ``G`` turns the target's body frame (left: left upper
leg minus right upper leg, up: hips to head) into the source's, so a figure built facing
-Y or lying along Z is driven too. Because ``A`` is measured between rest poses, a T-pose
source drives an A-pose target (the arms are laid down by ``A`` before the motion is
applied), and because everything is model space, the joints' local axes never meet.

**Root.** The target's hips move by the source's hips position in model space times
``scale``, the ratio of leg lengths (:func:`leg_length`: the hips' height over the soles with
the legs straight down), turned by ``G^-1``: scaled about the origin,
so a floor at ``y = 0`` stays at ``y = 0`` and a cadence keeps its stride per leg length.
Joints above the hips (an armature node, a ``root`` bone) keep their rest transforms and the
hips carry the travel (as :func:`armatura.skeleton.carry.carry_motion_to` does).

**Unmapped joints** (fingers, face, twist bones, CMU's ``LHipJoint``) keep their rest local
transforms; every joint keeps its rest translation and scale except the hips' translation, so
the target keeps its own bone lengths.

Round trips are exact for the roles' model rotations and the hips' position: the alignment
back is the inverse of the alignment there. What a round trip loses is what the target
cannot carry: the source's unmapped joints return at rest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from armatura._checks import Float
from armatura.errors import ValidationError
from armatura.math import quat, transform
from armatura.skeleton import Pose, Skeleton, local_to_model
from armatura.skeleton.bone_map import BoneMap
from armatura.skeleton.fk import model_rotations

__all__ = ["CHAINS", "RetargetMap", "leg_length", "retarget", "retarget_map"]

#: The role chains a bone direction follows (a role's bone points to the next role present).
CHAINS: tuple[tuple[str, ...], ...] = (
    ("hips", "spine", "chest", "upperChest", "neck", "head"),
    *(
        tuple(side + part for part in ("Shoulder", "UpperArm", "LowerArm", "Hand"))
        for side in ("left", "right")
    ),
    *(
        tuple(side + part for part in ("UpperLeg", "LowerLeg", "Foot", "Toes"))
        for side in ("left", "right")
    ),
)
_TINY = 1e-6  # a bone shorter than this fraction of the figure has no direction


@dataclass(frozen=True, slots=True)
class RetargetMap:
    """What :func:`retarget` needs, measured once on the two rest poses.

    ``roles``: the roles both maps have, in :data:`~armatura.skeleton.bone_map.ROLES` order;
    ``alignment (R, 4)``: per role, the rotation ``A`` (module docstring); ``facing (4,)``:
    ``G``; ``scale``: the ratio of the target's leg length to the source's.
    """

    source: BoneMap
    target: BoneMap
    roles: tuple[str, ...]
    alignment: Float
    facing: Float
    scale: float

    def __post_init__(self) -> None:
        if not isinstance(self.source, BoneMap) or not isinstance(self.target, BoneMap):
            raise ValidationError("source, target: expected BoneMap instances")
        a = np.asarray(self.alignment, dtype=np.float64)
        if a.shape != (len(self.roles), 4):
            raise ValidationError(
                f"alignment: expected shape ({len(self.roles)}, 4), got {a.shape}"
            )
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValidationError(f"scale: expected a positive number, got {self.scale}")

    def inverse(self) -> RetargetMap:
        """The map from the target back to the source."""
        return retarget_map(self.target, self.source)


def _rest_positions(skeleton: Skeleton) -> Float:
    return local_to_model(skeleton)[:, :3, 3]


def _body_frame(bones: BoneMap) -> Float:
    """Rest body frame ``(3, 3)``: columns left, up, forward (left x up)."""
    p = _rest_positions(bones.skeleton)
    left = p[bones["leftUpperLeg"]] - p[bones["rightUpperLeg"]]
    up = p[bones["head"]] - p[bones["hips"]]
    if np.linalg.norm(up) == 0.0 or np.linalg.norm(left) == 0.0:
        raise ValidationError("bone map: the rest head, hips and upper legs coincide")
    up = up / np.linalg.norm(up)
    left = left - np.dot(left, up) * up
    if np.linalg.norm(left) < 1e-9:
        raise ValidationError("bone map: the rest upper legs line up with the spine")
    left = left / np.linalg.norm(left)
    return np.stack([left, up, np.cross(left, up)], axis=-1)


def leg_length(bones: BoneMap) -> float:
    """The height of the hips joint over the soles with the legs straight down: the hips'
    rest height above the upper-leg joints, plus the upper and lower leg bones, plus the rest
    height of the ankles above the lowest foot or toe joint (heights along the body's up, the
    mean of both sides), in the skeleton's units. A rest pose with splayed or bent legs gives
    the same length as a straight one."""
    p = _rest_positions(bones.skeleton)
    up = _body_frame(bones)[:, 1]
    total = 0.0
    for side in ("left", "right"):
        hip, knee, ankle = (bones[side + part] for part in ("UpperLeg", "LowerLeg", "Foot"))
        low = min(np.dot(p[j], up) for j in (ankle, bones.get(side + "Toes") or ankle))
        total += float(
            np.dot(p[bones["hips"]] - p[hip], up)
            + np.linalg.norm(p[knee] - p[hip])
            + np.linalg.norm(p[ankle] - p[knee])
            + np.dot(p[ankle], up)
            - low
        )
    length = total / 2.0
    if not length > 0.0:
        raise ValidationError(f"bone map: the legs have no length in the rest pose ({length:g})")
    return length


def _bone(bones: BoneMap, roles: set[str], role: str, size: float) -> Float | None:
    """The rest bone of ``role``: to the next role of its chain (both maps have it) that lies
    apart from it; None when there is none."""
    p = _rest_positions(bones.skeleton)
    for chain in CHAINS:
        if role in chain:
            for nxt in chain[chain.index(role) + 1 :]:
                if nxt in roles:
                    d = p[bones[nxt]] - p[bones[role]]
                    if np.linalg.norm(d) > _TINY * size:
                        return d
    return None


def retarget_map(source: BoneMap, target: BoneMap) -> RetargetMap:
    """Measure the rest poses of ``source`` and ``target`` (module docstring)."""
    if not isinstance(source, BoneMap):
        raise ValidationError(f"source: expected a BoneMap, got {type(source).__name__}")
    if not isinstance(target, BoneMap):
        raise ValidationError(f"target: expected a BoneMap, got {type(target).__name__}")
    common = set(source.roles) & set(target.roles)
    roles = tuple(r for r in source.roles if r in common)  # ROLES order: parents first
    frame_s, frame_t = _body_frame(source), _body_frame(target)
    g = quat.from_matrix(frame_s @ frame_t.T)
    size_s = float(np.ptp(_rest_positions(source.skeleton), axis=0).max())
    size_t = float(np.ptp(_rest_positions(target.skeleton), axis=0).max())
    found: dict[str, Float] = {}
    for role in roles:
        ds = _bone(source, common, role, size_s)
        dt = _bone(target, common, role, size_t)
        if ds is None or dt is None:
            continue
        found[role] = quat.multiply(quat.from_two_vectors(quat.rotate(g, dt), ds), g)
    alignment = np.empty((len(roles), 4))
    for k, role in enumerate(roles):
        a = found.get(role)
        up: str | None = role
        while a is None and up is not None:  # no bone of its own: its parent role's alignment
            up = _parent_role(up, common)
            a = g if up is None else found.get(up)
        alignment[k] = a
    scale = leg_length(target) / leg_length(source)
    return RetargetMap(source, target, roles, alignment, g, scale)


def _parent_role(role: str, roles: set[str]) -> str | None:
    for chain in CHAINS:
        if role in chain:
            before = [r for r in chain[: chain.index(role)] if r in roles]
            if before:
                return before[-1]
    if role.endswith(("Shoulder", "UpperArm")):
        return next((r for r in ("upperChest", "chest", "spine") if r in roles), "hips")
    if role.endswith("UpperLeg"):
        return "hips"
    return None


def retarget(mapping: RetargetMap, pose: Pose) -> Pose:
    """The target's local poses ``(..., J_target, .)`` for source local poses ``pose``
    ``(..., J_source, .)`` (module docstring)."""
    if not isinstance(mapping, RetargetMap):
        raise ValidationError(f"mapping: expected a RetargetMap, got {type(mapping).__name__}")
    source, target = mapping.source.skeleton, mapping.target.skeleton
    if not isinstance(pose, Pose) or pose.joint_count != len(source):
        got = pose.joint_count if isinstance(pose, Pose) else type(pose).__name__
        raise ValidationError(
            f"pose: expected a Pose of the source's {len(source)} joints, got {got}"
        )
    batch = pose.shape
    s_rot = model_rotations(source, pose.rotation)
    s_rest = model_rotations(source, source.rest.rotation)
    t_rest = model_rotations(target, target.rest.rotation)
    hips_s = mapping.source["hips"]
    hips_position = local_to_model(source, pose)[..., hips_s, :3, 3]
    desired: dict[int, Float] = {}
    for k, role in enumerate(mapping.roles):
        js, jt = mapping.source[role], mapping.target[role]
        change = quat.multiply(s_rot[..., js, :], quat.conjugate(s_rest[js]))
        desired[jt] = quat.multiply(change, quat.multiply(mapping.alignment[k], t_rest[jt]))
    rest = target.rest.broadcast_to(batch)
    translation = rest.translation.copy()
    rotation = rest.rotation.copy()
    model = np.empty((*batch, len(target), 4))
    for j, p in enumerate(target.parents.tolist()):
        if j in desired:
            parent = model[..., p, :] if p >= 0 else quat.identity(batch)
            rotation[..., j, :] = quat.multiply(quat.conjugate(parent), desired[j])
        model[..., j, :] = (
            quat.multiply(model[..., p, :], rotation[..., j, :]) if p >= 0 else rotation[..., j, :]
        )
    hips_t = mapping.target["hips"]
    where = mapping.scale * quat.rotate(quat.conjugate(mapping.facing), hips_position)
    above = int(target.parents[hips_t])
    if above >= 0:  # joints above the hips stay at rest; the hips carry the travel
        where = transform.transform_points(transform.inverse(local_to_model(target)[above]), where)
    translation[..., hips_t, :] = where
    return Pose(translation, quat.normalize(rotation), rest.scale.copy())
