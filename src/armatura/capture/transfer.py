"""A capture onto a character in one call: retarget, find the contacts, plant them.

:func:`transfer` runs the three steps of ``docs/capture.md`` on sampled source poses:
:func:`~armatura.capture.retarget.retarget` every frame; find the contacts of the source's
feet, toes and hands (:func:`~armatura.capture.contacts.find_contacts`, in meters, on the
source's model space); and keep them planted on the target
(:func:`~armatura.capture.plant.plant`). :func:`naive_retarget` is the baseline the figures
stand beside: local rotations copied by joint name, the root translation unscaled.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armatura._checks import finite
from armatura.capture.contacts import CONTACT_HEIGHT, CONTACT_SPEED, MIN_DURATION, find_contacts
from armatura.capture.plant import BLEND, plant
from armatura.capture.retarget import RetargetMap, retarget
from armatura.errors import ValidationError
from armatura.math import quat, transform
from armatura.skeleton import Pose, local_to_model

__all__ = ["CONTACT_ROLES", "Transfer", "naive_retarget", "source_contacts", "transfer"]

#: The roles whose contacts are found and planted.
CONTACT_ROLES = ("leftFoot", "leftToes", "leftHand", "rightFoot", "rightToes", "rightHand")


@dataclass(frozen=True, slots=True)
class Transfer:
    """The target's poses ``(T, J, .)`` (planted), the poses before planting, and the
    contacts found on the source (role -> mask ``(T,)``)."""

    pose: Pose
    unplanted: Pose
    contacts: Mapping[str, NDArray[np.bool_]]


def source_contacts(
    mapping: RetargetMap,
    pose: Pose,
    times: ArrayLike,
    *,
    height: float = CONTACT_HEIGHT,
    speed: float = CONTACT_SPEED,
    min_duration: float = MIN_DURATION,
) -> dict[str, NDArray[np.bool_]]:
    """Contacts of the source's feet, toes and hands (the roles both maps have) in ``pose``
    ``(T, J_source, .)`` at ``times (T,)``: the feet on each one's lowest height, the hands
    on the lowest foot's."""
    roles = [r for r in CONTACT_ROLES if r in mapping.roles]
    feet = [r for r in roles if not r.endswith("Hand")]
    hands = [r for r in roles if r.endswith("Hand")]
    skeleton = mapping.source.skeleton
    model = local_to_model(skeleton, pose)
    out: dict[str, NDArray[np.bool_]] = {}
    floor: float | str = "lowest"
    for group in (feet, hands):  # hands touch the floor the feet stand on
        if not group:
            continue
        positions = model[:, [mapping.source[r] for r in group]][..., :3, 3]
        found = find_contacts(
            positions, times, height=height, speed=speed, min_duration=min_duration,
            ground=floor,  # type: ignore[arg-type]
        )  # fmt: skip
        out.update({r: found[:, k] for k, r in enumerate(group) if found[:, k].any()})
        floor = float(positions[..., 1].min())
    return out


def transfer(
    mapping: RetargetMap,
    pose: Pose,
    times: ArrayLike,
    *,
    contacts: bool = True,
    height: float = CONTACT_HEIGHT,
    speed: float = CONTACT_SPEED,
    min_duration: float = MIN_DURATION,
    blend: float = BLEND,
) -> Transfer:
    """Source poses ``(T, J_source, .)`` at ``times (T,)`` (meters) on the target of
    ``mapping``; ``contacts=False`` skips the planting."""
    if not isinstance(pose, Pose) or len(pose.shape) != 1:
        raise ValidationError("pose: expected a Pose of shape (T, J, .)")
    t = finite(times, "times")
    if t.shape != pose.shape:
        raise ValidationError(f"times: expected shape {pose.shape}, got {t.shape}")
    moved = retarget(mapping, pose)
    if not contacts or t.size < 2:
        return Transfer(moved, moved, {})
    found = source_contacts(mapping, pose, t, height=height, speed=speed, min_duration=min_duration)
    source = local_to_model(mapping.source.skeleton, pose)[..., :3, 3]
    back = quat.conjugate(mapping.facing)
    follow = {r: mapping.scale * quat.rotate(back, source[:, mapping.source[r]]) for r in found}
    planted = plant(mapping.target, moved, t, found, blend=blend, follow=follow)
    return Transfer(planted, moved, found)


def naive_retarget(mapping: RetargetMap, pose: Pose) -> Pose:
    """The baseline: each target joint takes the local rotation of the source joint of the
    same name, else of the source joint of its role (others keep their rest), and the hips
    the source hips' model position, unscaled."""
    source, target = mapping.source.skeleton, mapping.target.skeleton
    if not isinstance(pose, Pose) or pose.joint_count != len(source):
        raise ValidationError(f"pose: expected a Pose of the source's {len(source)} joints")
    out = target.rest.broadcast_to(pose.shape)
    rotation, translation = out.rotation.copy(), out.translation.copy()
    lookup = {n: j for j, n in enumerate(source.names)}
    by_role = {mapping.target[r]: mapping.source[r] for r in mapping.roles}
    for j, name in enumerate(target.names):
        k = lookup.get(name, by_role.get(j))
        if k is not None:
            rotation[..., j, :] = pose.rotation[..., k, :]
    hips = mapping.target["hips"]
    where = local_to_model(source, pose)[..., mapping.source["hips"], :3, 3]
    parent = int(target.parents[hips])
    if parent >= 0:
        where = transform.transform_points(transform.inverse(local_to_model(target)[parent]), where)
    translation[..., hips, :] = where
    return Pose(translation, rotation, out.scale.copy())
