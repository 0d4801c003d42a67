"""Keep contacts planted: pin a foot, a toe or a hand where it rests, by two-bone IK.

A retargeted motion slides where the source did not: the target's legs are longer or shorter
than the travel scaled for them, and its feet sit differently on its legs. :func:`plant`
takes the contacts found on the source (:func:`armatura.capture.contacts.find_contacts`, one
mask per role) and, for each contact interval, pins the target's joint at one point: the mean
of where the retargeted motion puts it over the interval. Around each interval the pin fades
in and out over ``blend`` seconds (at most half the gap to the next interval, so two pins
never overlap): ``goal = fk + w (pin - fk)``, ``w`` 1 inside, falling linearly to 0.

A source foot in contact is not always still: a dragged foot stays low and slow for seconds
while the body walks on. With ``follow`` (role -> the source joint's track carried into the
target's space: scaled by the leg-length ratio, turned by the facing), a pin moves as the
source joint does about its mean over the contact: ``pin(t) = mean(fk - follow) + follow(t)``.
A planted source foot gives a planted target foot; a dragged one is dragged alike, and stays
within the target leg's reach.

Per leg: the ankle (``foot`` role) goes to its goal by :func:`armatura.ik.two_bone.two_bone`
on upper leg, lower leg, foot (the current bend plane kept); where only the toes are pinned
the ankle goes where it puts the toe on its pin with the foot's orientation as retargeted.
The foot keeps its retargeted model rotation, then swings (shortest arc) so its toe points at
the toe's goal. Per arm: the hand (``hand`` role) on upper arm, lower arm, hand, the hand
keeping its model rotation. Joints of other roles are not touched.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, finite, positive
from armatura.capture.contacts import contact_intervals
from armatura.errors import ValidationError
from armatura.ik.two_bone import two_bone
from armatura.math import quat
from armatura.skeleton import Pose, local_to_model
from armatura.skeleton.bone_map import BoneMap
from armatura.skeleton.fk import model_rotations

__all__ = ["BLEND", "pin_goals", "plant"]

BLEND = 0.1
"""Default time (s) a pin fades in before a contact and out after it."""

_LIMBS = tuple(
    (
        side + "Upper" + limb,
        side + "Lower" + limb,
        side + end,
        side + "Toes" if end == "Foot" else None,
    )
    for side in ("left", "right")
    for limb, end in (("Leg", "Foot"), ("Arm", "Hand"))
)


def pin_goals(
    positions: ArrayLike,
    times: ArrayLike,
    mask: ArrayLike,
    *,
    blend: float = BLEND,
    follow: ArrayLike | None = None,
) -> tuple[Float, Float]:
    """The goal ``(T, 3)`` and pin weight ``w (T,)`` of one joint's track ``positions (T,
    3)`` with contacts ``mask (T,)`` (module docstring). ``follow (T, 3)``: the source joint's
    track in the target's space; a pin then moves as it does about its mean over the contact
    (a foot the source drags is dragged alike, a planted one stays planted)."""
    p = finite(positions, "positions", (3,))
    t = finite(times, "times")
    m = np.asarray(mask, dtype=bool)
    if p.ndim != 2 or t.shape != p.shape[:1] or m.shape != t.shape:
        raise ValidationError(
            f"positions, times, mask: expected (T, 3), (T,), (T,), got {p.shape}, {t.shape}, "
            f"{m.shape}"
        )
    fade = positive(blend, "blend", zero=True)
    runs = contact_intervals(m)
    if runs.size == 0:
        return p.copy(), np.zeros(t.size)
    along = np.zeros_like(p) if follow is None else finite(follow, "follow", (3,))
    if along.shape != p.shape:
        raise ValidationError(f"follow: expected shape {p.shape}, got {along.shape}")
    csum = np.concatenate([np.zeros((1, 3)), np.cumsum(p - along, axis=0)])
    pins = (csum[runs[:, 1] + 1] - csum[runs[:, 0]]) / (runs[:, 1] - runs[:, 0] + 1)[:, None]
    start, end = t[runs[:, 0]], t[runs[:, 1]]
    gap_before = np.concatenate([[np.inf], start[1:] - end[:-1]])
    gap_after = np.concatenate([start[1:] - end[:-1], [np.inf]])
    prev = np.clip(np.searchsorted(start, t, side="right") - 1, 0, len(runs) - 1)
    nxt = np.minimum(prev + 1, len(runs) - 1)
    d_prev = np.where(t >= start[prev], np.maximum(t - end[prev], 0.0), np.inf)
    d_next = np.where(t < start[nxt], start[nxt] - t, np.inf)
    take_next = d_next < d_prev
    k = np.where(take_next, nxt, prev)
    d = np.where(take_next, d_next, d_prev)
    ramp = np.minimum(fade, 0.5 * np.where(take_next, gap_before[k], gap_after[k]))
    inside = d <= 0.0
    w = np.where(inside, 1.0, np.clip(1.0 - d / np.where(ramp > 0, ramp, 1.0), 0.0, 1.0))
    w = np.where(~inside & (ramp <= 0), 0.0, w)
    return p + w[:, None] * (pins[k] + along - p), w


def plant(
    bones: BoneMap,
    pose: Pose,
    times: ArrayLike,
    contacts: Mapping[str, ArrayLike],
    *,
    blend: float = BLEND,
    follow: Mapping[str, ArrayLike] | None = None,
) -> Pose:
    """``pose (T, J, .)`` on ``bones.skeleton`` with the contacts of ``contacts`` (role ->
    mask ``(T,)``; roles ``leftFoot``, ``leftToes``, ``leftHand`` and the right ones)
    pinned; ``follow``: role -> the source joint's track ``(T, 3)`` in the target's space
    (module docstring)."""
    if not isinstance(bones, BoneMap):
        raise ValidationError(f"bones: expected a BoneMap, got {type(bones).__name__}")
    skeleton = bones.skeleton
    if not isinstance(pose, Pose) or pose.joint_count != len(skeleton) or len(pose.shape) != 1:
        raise ValidationError(f"pose: expected a Pose of shape (T, {len(skeleton)}, .)")
    t = finite(times, "times")
    if t.shape != pose.shape:
        raise ValidationError(f"times: expected shape {pose.shape}, got {t.shape}")
    known = {r for limb in _LIMBS for r in limb[2:] if r is not None}
    for role, mask in contacts.items():
        if role not in known:
            raise ValidationError(f"contacts: expected roles among {sorted(known)}, got {role!r}")
        if np.shape(mask) != t.shape:
            raise ValidationError(
                f"contacts[{role!r}]: expected shape {t.shape}, got {np.shape(mask)}"
            )
    rotation = pose.rotation.copy()
    for upper, lower, end, toe in _LIMBS:
        if upper not in bones.roles or end not in bones.roles:
            continue
        toe_mask = contacts.get(toe) if toe is not None and toe in bones.roles else None
        end_mask = contacts.get(end)
        if end_mask is None and toe_mask is None:
            continue
        current = Pose(pose.translation, rotation, pose.scale)
        model = local_to_model(skeleton, current)[..., :3, 3]
        rot_model = model_rotations(skeleton, rotation)
        j_end = bones[end]
        goal = model[:, j_end]
        w_end = np.zeros(t.size)
        if end_mask is not None:
            goal, w_end = pin_goals(
                model[:, j_end], t, end_mask, blend=blend, follow=(follow or {}).get(end)
            )
        w_toe = np.zeros(t.size)
        toe_goal = None
        if toe_mask is not None and toe is not None:
            j_toe = bones[toe]
            toe_goal, w_toe = pin_goals(
                model[:, j_toe], t, toe_mask, blend=blend, follow=(follow or {}).get(toe)
            )
            from_toe = toe_goal - (model[:, j_toe] - model[:, j_end])
            goal = goal + ((1.0 - w_end) * w_toe)[:, None] * (from_toe - goal)
        rows = np.flatnonzero((w_end > 0) | (w_toe > 0))
        if rows.size == 0:
            continue
        chain = (bones[upper], bones[lower], j_end)
        solved = two_bone(skeleton, current[rows], chain, goal[rows])
        rotation[rows, chain[0]] = solved.rotations_local[:, 0]
        rotation[rows, chain[1]] = solved.rotations_local[:, 1]
        keep = rot_model[rows, j_end]  # the end joint keeps its model rotation
        have = None
        if toe_goal is not None and toe is not None:
            have = model[rows][:, bones[toe]] - model[rows][:, j_end]
        if toe_goal is not None and have is not None and np.linalg.norm(have, axis=-1).min() > 0:
            after = Pose(pose.translation[rows], rotation[rows], pose.scale[rows])
            placed = local_to_model(skeleton, after)[..., :3, 3]
            want = toe_goal[rows] - placed[:, j_end]
            want = np.where(np.linalg.norm(want, axis=-1)[:, None] > 0, want, have)
            swing = quat.slerp(
                quat.identity(rows.size), quat.from_two_vectors(have, want), w_toe[rows]
            )
            keep = quat.multiply(swing, keep)
        parent = model_rotations(skeleton, rotation[rows])[:, int(skeleton.parents[j_end])]
        rotation[rows, j_end] = quat.multiply(quat.conjugate(parent), keep)
    return Pose(pose.translation, quat.normalize(rotation), pose.scale)
