"""Calibration: the user's body measurements, and an avatar skeleton scaled to them.

:class:`Body` holds the lengths the three-point solver needs (meters). It comes from

- :func:`measure`: a rest skeleton and its :class:`~armatura.vr.rig.AvatarRig`;
- :func:`calibrate_from_height`: a standing height (and optionally the fingertip arm span),
  with the segment-length ratios of Drillis & Contini (1966), *Body Segment Parameters*
  (New York University, report 1166-03), as drawn in D. A. Winter, *Biomechanics and Motor
  Control of Human Movement* (4th ed., 2009), fig. 4.1, as fractions of the height ``H``:
  eye 0.936, chin 0.870, shoulder 0.818, hip (greater trochanter) 0.530, ankle 0.039; shoulder
  width 0.259, hip width 0.191; upper arm 0.186, forearm 0.146, hand 0.108, thigh 0.245,
  shin 0.246. The torso (hip to shoulder joints) is 0.818 - 0.530 = 0.288 H and the neck
  (shoulder joints to the head joint, taken at the chin level) 0.870 - 0.818 = 0.052 H;
- :func:`calibrate_from_pose`: one sample of the devices with the user in a T-pose or A-pose:
  the height from the headset (at eye level: ``H = eye height / 0.936``), the arm lengths from
  the controllers' distance to the shoulders (placed by the ratios). With ``arm_span`` (or the
  span measured in the pose) the shoulder width and the arm segments scale together, keeping
  the Drillis-Contini proportions among them.

:func:`scale_avatar` returns a skeleton whose :func:`measure` equals a given body: each
measurement owns a set of joint offsets (upper arm: the forearm joint's offset; torso: the spine
offsets; ...) that is scaled by one factor, solved exactly because every measurement is affine
in that factor; offset directions are kept, and a body equal to ``measure(skeleton)`` returns
the skeleton unchanged. The height then follows from the segments.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from armatura._checks import Float, positive
from armatura.errors import ValidationError
from armatura.skeleton import Pose, Skeleton, model_positions
from armatura.vr.rig import AvatarRig

__all__ = [
    "DRILLIS_CONTINI",
    "Body",
    "calibrate_from_height",
    "calibrate_from_pose",
    "measure",
    "scale_avatar",
]

#: fractions of the standing height (Drillis & Contini 1966, Winter 2009 fig. 4.1)
DRILLIS_CONTINI: dict[str, float] = {
    "eye": 0.936, "chin": 0.870, "shoulder": 0.818, "hip": 0.530, "ankle": 0.039,
    "shoulder_width": 0.259, "hip_width": 0.191, "upper_arm": 0.186, "forearm": 0.146,
    "hand": 0.108, "thigh": 0.245, "shin": 0.246,
}  # fmt: skip


@dataclass(frozen=True, slots=True)
class Body:
    """Body measurements in meters (all finite, >= 0; height and eye height > 0).

    ``shoulder_width`` and ``hip_width``: between the upper-arm and the thigh joints;
    ``torso``: height of the shoulder joints above the hip joints; ``neck``: of the head joint
    above the shoulder joints; ``hand``: wrist to the farthest hand joint (0 if none);
    ``ankle_height``: ankle joint above the floor.
    """

    height: float
    eye_height: float
    shoulder_width: float
    hip_width: float
    torso: float
    neck: float
    upper_arm: float
    forearm: float
    hand: float
    thigh: float
    shin: float
    ankle_height: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise ValidationError(f"{f.name}: expected a number, got {value!r}")
            if not np.isfinite(value) or value < 0.0:
                raise ValidationError(f"{f.name}: expected a finite number >= 0, got {value}")
            object.__setattr__(self, f.name, float(value))
        for name in ("height", "eye_height"):
            if getattr(self, name) <= 0.0:
                raise ValidationError(f"{name}: expected a positive number, got 0")

    @property
    def wrist_span(self) -> float:
        """Wrist-to-wrist distance in a T-pose: shoulder width + 2 (upper arm + forearm)."""
        return self.shoulder_width + 2.0 * (self.upper_arm + self.forearm)

    @property
    def arm_span(self) -> float:
        """Fingertip span in a T-pose: :attr:`wrist_span` + 2 hands."""
        return self.wrist_span + 2.0 * self.hand

    @property
    def shoulder_height(self) -> float:
        """Shoulder joints above the floor for straight vertical legs."""
        return self.ankle_height + self.shin + self.thigh + self.torso


def _ratio_body(height: float, arm_scale: float = 1.0) -> Body:
    r = DRILLIS_CONTINI
    return Body(
        height=height,
        eye_height=r["eye"] * height,
        shoulder_width=r["shoulder_width"] * height * arm_scale,
        hip_width=r["hip_width"] * height,
        torso=(r["shoulder"] - r["hip"]) * height,
        neck=(r["chin"] - r["shoulder"]) * height,
        upper_arm=r["upper_arm"] * height * arm_scale,
        forearm=r["forearm"] * height * arm_scale,
        hand=r["hand"] * height * arm_scale,
        thigh=r["thigh"] * height,
        shin=r["shin"] * height,
        ankle_height=r["ankle"] * height,
    )


def calibrate_from_height(height: float, arm_span: float | None = None) -> Body:
    """A body of standing ``height`` with Drillis-Contini proportions; a fingertip
    ``arm_span`` scales the shoulder width and arm segments together to match it."""
    h = positive(height, "height")
    body = _ratio_body(h)
    if arm_span is None:
        return body
    return _ratio_body(h, positive(arm_span, "arm_span") / body.arm_span)


def _point(x: ArrayLike, name: str) -> Float:
    p = np.asarray(x, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise ValidationError(f"{name}: expected a finite point of shape (3,), got {p.tolist()}")
    return p


def calibrate_from_pose(
    head: ArrayLike,
    left: ArrayLike,
    right: ArrayLike,
    *,
    pose: Literal["t", "a"] = "t",
    head_offset: ArrayLike = (0.0, 0.0, 0.0),
    hand_offset: ArrayLike = (0.0, 0.0, 0.0),
    floor: float = 0.0,
) -> Body:
    """A body from one sample of the headset (``head``, at the eyes) and the controllers.

    ``head_offset``: the eyes relative to the headset position (world axes);
    ``hand_offset``: the controller grip relative to the left wrist in the T/A-pose (world axes,
    +X outward for the left hand; mirrored in x for the right). ``pose`` "t" expects the arms
    within 25 degrees of horizontal, "a" 25-70 degrees below it (ValidationError otherwise).
    The shoulders sit centred between the hands, across the line joining them, at the
    Drillis-Contini width, level with the hands (T-pose) or at the Drillis-Contini height
    (A-pose); the arm length is the mean wrist-to-shoulder distance.
    """
    if pose not in ("t", "a"):
        raise ValidationError(f"pose: expected 't' or 'a', got {pose!r}")
    eye = _point(head, "head") + _point(head_offset, "head_offset")
    off = _point(hand_offset, "hand_offset")
    wrists = np.stack([_point(left, "left") - off, _point(right, "right") - off * [-1, 1, 1]])
    ground = float(floor)
    eye_height = eye[1] - ground
    if not eye_height > 0.0:
        raise ValidationError(f"head: expected the headset above the floor, got y = {eye[1]}")
    height = eye_height / DRILLIS_CONTINI["eye"]
    across = wrists[0] - wrists[1]
    across[1] = 0.0
    width = float(np.linalg.norm(across))
    if width < 0.1 * height:
        raise ValidationError(
            f"left, right: expected the hands apart in a {pose.upper()}-pose, got {width:.3f} m"
        )
    side = across / width
    r = DRILLIS_CONTINI
    base = _ratio_body(height)
    # T-pose: the shoulders are level with the hands; A-pose: at the Drillis-Contini height
    shoulder_y = float(np.mean(wrists[:, 1])) if pose == "t" else ground + r["shoulder"] * height
    middle = wrists.mean(axis=0)  # the arms hang symmetrically in the frontal plane
    centre = np.array([middle[0], shoulder_y, middle[2]])
    arm0 = base.upper_arm + base.forearm
    scale = 1.0
    for _ in range(8):  # fixed point: the shoulder width scales with the arms
        half = 0.5 * base.shoulder_width * scale
        shoulders = np.stack([centre + half * side, centre - half * side])
        reach = float(np.mean(np.linalg.norm(wrists - shoulders, axis=-1)))
        scale = reach / arm0
    drop = ground + r["shoulder"] * height - wrists[:, 1]  # from Drillis-Contini shoulders
    angle = np.degrees(np.arcsin(np.clip(drop / max(reach, 1e-9), -1.0, 1.0)))
    low, high = (-25.0, 25.0) if pose == "t" else (25.0, 70.0)
    if np.any(angle < low) or np.any(angle > high):
        raise ValidationError(
            f"left, right: expected arms {low:g} to {high:g} degrees below horizontal for a "
            f"{pose.upper()}-pose, got {np.round(angle, 1).tolist()}"
        )
    return _ratio_body(height, scale)


def _heights(rig: AvatarRig, positions: Float) -> dict[str, float]:
    """The measurements of :class:`Body` from rest model positions ``(J, 3)``."""
    s = rig.skeleton
    left, right = rig.left, rig.right
    floor = float(positions[:, 1].min())

    def dist(a: int, b: int) -> float:
        return float(np.linalg.norm(positions[a] - positions[b]))

    def mean_dist(part: str, child: str) -> float:
        return 0.5 * sum(dist(getattr(x, part), getattr(x, child)) for x in (left, right))

    def hand_length(limb: int) -> float:
        sub = list(s.subtree(limb))[1:]
        return float(np.max(np.linalg.norm(positions[sub] - positions[limb], axis=-1))) if sub \
            else 0.0  # fmt: skip

    head = rig.head
    top_joints = list(s.subtree(head))
    top = float(positions[top_joints, 1].max())
    head_height = positions[head, 1] - floor
    height = top - floor if len(top_joints) > 1 else head_height / DRILLIS_CONTINI["chin"]
    shoulder_y = 0.5 * (positions[left.upper_arm, 1] + positions[right.upper_arm, 1])
    hip_y = 0.5 * (positions[left.thigh, 1] + positions[right.thigh, 1])
    return {
        "height": float(height),
        "eye_height": float(height * DRILLIS_CONTINI["eye"]),
        "shoulder_width": dist(left.upper_arm, right.upper_arm),
        "hip_width": dist(left.thigh, right.thigh),
        "torso": float(shoulder_y - hip_y),
        "neck": float(positions[head, 1] - shoulder_y),
        "upper_arm": mean_dist("upper_arm", "forearm"),
        "forearm": mean_dist("forearm", "hand"),
        "hand": 0.5 * (hand_length(left.hand) + hand_length(right.hand)),
        "thigh": mean_dist("thigh", "shin"),
        "shin": mean_dist("shin", "foot"),
        "ankle_height": float(0.5 * (positions[left.foot, 1] + positions[right.foot, 1]) - floor),
    }


def _check_rig(skeleton: Skeleton, rig: AvatarRig) -> None:
    if not isinstance(rig, AvatarRig):
        raise ValidationError(f"rig: expected an AvatarRig, got {type(rig).__name__}")
    if not isinstance(skeleton, Skeleton):
        raise ValidationError(f"skeleton: expected a Skeleton, got {type(skeleton).__name__}")
    if skeleton.names != rig.skeleton.names:
        raise ValidationError("rig: expected a rig of this skeleton (joint names differ)")


def measure(skeleton: Skeleton, rig: AvatarRig) -> Body:
    """The measurements of a rest ``skeleton`` (its rest pose, floor at its lowest joint).

    Left and right are averaged. The height is the top of the head subtree above the floor,
    or, with no joint above the head, the head joint's height / 0.870 (taken at chin level).
    """
    _check_rig(skeleton, rig)
    values = _heights(rig, model_positions(skeleton, skeleton.rest))
    return Body(**{k: max(v, 0.0) for k, v in values.items()})


def _descendants(skeleton: Skeleton, joint: int) -> list[int]:
    return list(skeleton.subtree(joint))[1:]


def scale_avatar(skeleton: Skeleton, rig: AvatarRig, body: Body) -> Skeleton:
    """``skeleton`` with its offsets scaled so that ``measure`` gives ``body`` (see module)."""
    _check_rig(skeleton, rig)
    if not isinstance(body, Body):
        raise ValidationError(f"body: expected a Body, got {type(body).__name__}")
    limbs = rig.limbs
    translation = skeleton.rest.translation.copy()

    def chain_below(top: int, joint: int) -> list[int]:
        return skeleton.chain(top, joint)[1:]

    def each(*names: str) -> list[int]:
        return [int(getattr(x, n)) for x in limbs for n in names if getattr(x, n) >= 0]

    arms = each("clavicle", "upper_arm") if limbs[0].clavicle >= 0 else each("upper_arm")
    hands = [j for x in limbs for j in _descendants(skeleton, x.hand)]
    toes = [j for x in limbs for j in _descendants(skeleton, x.foot)]
    hips = [j for x in limbs for j in chain_below(rig.pelvis, x.thigh)]
    owners: list[tuple[str, list[int]]] = [
        ("upper_arm", each("forearm")), ("forearm", each("hand")), ("hand", hands),
        ("thigh", each("shin")), ("shin", each("foot")), ("ankle_height", toes),
        ("shoulder_width", arms), ("hip_width", hips),
        ("torso", list(rig.spine)), ("neck", [*rig.neck, rig.head]),
    ]  # fmt: skip
    rest = skeleton.rest

    def value(name: str, joints: list[int], k: float) -> float:
        t = translation.copy()
        t[joints] *= k
        pos = model_positions(skeleton, Pose(t, rest.rotation, rest.scale))
        return _heights(rig, pos)[name]

    for name, joints in owners:
        if not joints:
            continue
        target = getattr(body, name)
        v0, v1 = value(name, joints, 0.0), value(name, joints, 1.0)
        if abs(v1 - v0) <= 1e-12 * max(1.0, abs(v1)) or abs(v1 - target) <= 1e-12:
            continue
        k = (target - v0) / (v1 - v0)
        if k <= 0.0:
            raise ValidationError(
                f"body: {name} = {target} is out of reach for this skeleton (needs scale {k:.3g})"
            )
        translation[joints] *= k
    return Skeleton(skeleton.names, skeleton.parents, Pose(translation, rest.rotation, rest.scale))
